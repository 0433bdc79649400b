# Dynamic SMC with the exponential reaching term (K₃^min(|σ|, sigma_cap) − 1) sign(σ); plain surface (γ = 1).
# Tuned by `exort tune` (exort.research.tuning): differential evolution, seed 0, population 12, 6 generations, 84 evaluations.
# Objective J (exort.research.tuning docstring) on paper_s1, paper_s2: 1000 (initial gains) -> 10.72.
# Held-out paper_s1_holdout: 454.9 -> 11.8.
# Knobs: k1, k2, k3; all other params as in dsmc_exp.yaml.
type: sliding_mode
description: DSMC with exponential term
params:
  law: dynamic
  bounded: false         # the printed sign law, unbounded (the paper protocol)
  alpha1: 1.5
  alpha2: 0.75
  gamma: 1.0
  k1: [3.15, 3.152, 102.9, 20.42, 312.3]
  k2: [42.62, 42.66, 1393.0, 276.4, 4226.0]
  exponential: true
  k3: 1.86
  sigma_cap: 30.0
