# Dynamic terminal SMC with the exponential term: σ = ṡ + α₂|s|^γ sign(s), γ = 1.3.
# Tuned by `exort tune` (exort.research.tuning): differential evolution, seed 0, population 12, 6 generations, 84 evaluations.
# Objective J (exort.research.tuning docstring) on paper_s1, paper_s2: 1000 (initial gains) -> 10.74.
# Held-out paper_s1_holdout: 496.4 -> 12.71.
# Knobs: k1, k2, k3; all other params as in dtsmc_exp.yaml.
type: sliding_mode
description: DTSMC with exponential term
params:
  law: dynamic
  bounded: false         # the printed sign law, unbounded (the paper protocol)
  alpha1: 1.5
  alpha2: 0.75
  gamma: 1.3
  k1: [3.955, 3.959, 129.3, 25.65, 392.2]
  k2: [32.94, 32.97, 1077.0, 213.6, 3267.0]
  exponential: true
  k3: 1.986
  sigma_cap: 30.0
