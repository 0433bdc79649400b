# Dynamic SMC: the law sets u̇ (u = ∫u̇, continuous); plain surface (γ = 1), no exponential term.
# Actuator-aware reaching law and surface as adtsmc_exp.yaml (α₁ = 2α₂ = 20 /s, reach_pole = 3α₁, the
# term within half of each drive's torque-rate limit); gains one scalar times M₁₁/M_ii, set by hand.
# Units: α 1/s, K₁ rad/s³, K₂ (rad/s³)/(rad/s²)^½, reach_pole 1/s.
# The paper-protocol version is configs/controllers/paper/dsmc.yaml.
type: sliding_mode
description: DSMC
params:
  law: dynamic
  alpha1: 20.0
  alpha2: 10.0
  gamma: 1.0
  k1: [20.0, 20.02, 653.6, 129.7, 1983.0]
  k2: [20.0, 20.02, 653.6, 129.7, 1983.0]
  reach_pole: 60.0
  reach_share: 0.5
