# Adaptive DTSMC with the exponential term: K̂₁, K̂₂ from the ELM (10 ReLU neurons), starting at K₁, K₂.
# Tuned by `exort tune` (exort.research.tuning): differential evolution, seed 0, population 12, 6 generations, 84 evaluations.
# Objective J (exort.research.tuning docstring) on paper_s1, paper_s2: 14.71 (initial gains) -> 10.7.
# Held-out paper_s1_holdout: 196.6 -> 12.55.
# Knobs: k1, k2, k3, elm.eta, elm.max_ratio; all other params as in adtsmc_exp.yaml.
type: sliding_mode
description: ADTSMC with exponential term
params:
  law: dynamic
  bounded: false         # the printed sign law, unbounded (the paper protocol)
  alpha1: 1.5
  alpha2: 0.75
  gamma: 1.3
  k1: [1.93, 1.931, 63.06, 12.51, 191.4]
  k2: [37.22, 37.25, 1216.0, 241.4, 3691.0]
  exponential: true
  k3: 1.866
  sigma_cap: 30.0
  gains: elm
  elm:
    neurons: 10
    seed: 7
    eta: 3.547
    dead_zone: 0.05
    leakage: 0.0
    sigma_cap: 30.0
    k1_min: [1.93, 1.931, 63.06, 12.51, 191.4]
    k1_max: [23.49, 23.51, 767.6, 152.3, 2330.0]
    k2_min: [37.22, 37.25, 1216.0, 241.4, 3691.0]
    k2_max: [453.1, 453.5, 14800.0, 2939.0, 44930.0]
