# Adaptive DTSMC with the exponential term: K̂₁, K̂₂ from the ELM (10 ReLU neurons), starting at K₁, K₂.
type: sliding_mode
description: "ADTSMC with exponential term"
params:
  law: dynamic
  alpha1: 1.5
  alpha2: 0.75
  gamma: 1.3
  k1: 9.5
  k2: 7.1
  exponential: true
  k3: 1.25
  sigma_cap: 30.0
  gains: elm
  elm:
    neurons: 10
    seed: 7
    eta: 2.0
    dead_zone: 0.05
    leakage: 0.0
    sigma_cap: 30.0
    k1_min: 9.5
    k1_max: 200.0
    k2_min: 7.1
    k2_max: 100.0
