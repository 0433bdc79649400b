# Dynamic terminal SMC with the exponential term: σ = ṡ + α₂|s|^γ sign(s), γ = 1.3.
type: sliding_mode
description: "DTSMC with exponential term"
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
