# Dynamic SMC with the exponential reaching term (K₃^min(|σ|, sigma_cap) − 1) sign(σ); plain surface (γ = 1).
# Tuned by `exort tune` (exort.tuning): differential evolution, seed 0, population 12, 6 generations, 84 evaluations.
# Objective J (exort.tuning docstring) on paper_s1, paper_s2: 10.64 (initial gains) -> 10.52.
# Held-out paper_s1_holdout: 11.78 -> 11.66.
# Knobs: k1, k2, k3; all other params as in dsmc_exp.yaml.
type: sliding_mode
description: DSMC with exponential term
params:
  law: dynamic
  alpha1: 1.5
  alpha2: 0.75
  gamma: 1.0
  k1: [68.65, 68.71, 2243.0, 445.2, 6807.0]
  k2: [2.159, 2.161, 70.55, 14.0, 214.1]
  exponential: true
  k3: 1.743
  sigma_cap: 30.0
