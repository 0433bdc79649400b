# Dynamic terminal SMC with the exponential term: σ = ṡ + α₂|s|^γ sign(s), γ = 1.3.
# Tuned by `exort tune` (exort.tuning): differential evolution, seed 0, population 12, 6 generations, 84 evaluations.
# Objective J (exort.tuning docstring) on paper_s1, paper_s2: 10.7 (initial gains) -> 10.61.
# Held-out paper_s1_holdout: 12.69 -> 13.42.
# Knobs: k1, k2, k3; all other params as in dtsmc_exp.yaml.
type: sliding_mode
description: DTSMC with exponential term
params:
  law: dynamic
  alpha1: 1.5
  alpha2: 0.75
  gamma: 1.3
  k1: [108.1, 108.2, 3533.0, 701.1, 10720.0]
  k2: [0.3444, 0.3446, 11.25, 2.233, 34.14]
  exponential: true
  k3: 1.621
  sigma_cap: 30.0
