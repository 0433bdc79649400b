# Dynamic SMC: the law sets u̇ (u = ∫u̇, continuous); plain surface (γ = 1), no exponential term.
# Units: α 1/s, K₁ rad/s³, K₂ (rad/s³)/(rad/s²)^½. Gains: the paper's initial parameters.
type: sliding_mode
description: "DSMC"
params:
  law: dynamic
  alpha1: 1.5
  alpha2: 0.75
  gamma: 1.0
  k1: 9.5
  k2: 7.1
