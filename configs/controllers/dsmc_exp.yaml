# Dynamic SMC with the exponential reaching term (K₃^min(|σ|, sigma_cap) − 1) sign(σ); plain surface (γ = 1).
type: sliding_mode
description: "DSMC with exponential term"
params:
  law: dynamic
  alpha1: 1.5
  alpha2: 0.75
  gamma: 1.0
  k1: 9.5
  k2: 7.1
  exponential: true
  k3: 1.25
  sigma_cap: 30.0
