# Dynamic SMC with the exponential reaching term (K₃^min(|σ|, cap) − 1) sign(σ); plain surface (γ = 1).
# Actuator-aware reaching law and surface as adtsmc_exp.yaml (α₁ = 2α₂ = 20 /s, reach_pole = 3α₁, the
# term within half of each drive's torque-rate limit); gains one scalar times M₁₁/M_ii (the tuner's shape).
# Units: α 1/s, K₁ rad/s³, K₂ (rad/s³)/(rad/s²)^½, reach_pole 1/s.
# The paper-protocol version is configs/controllers/paper/dsmc_exp.yaml.
# Tuned by `exort tune` (exort.research.tuning): Optuna cmaes, seed 1, population 12, 7 generations, 85 evaluations (20 pruned); best trial 79.
# Objective J (CVaR of target margins, exort.research.robust) on rehab_family#0, rehab_family#1, rehab_family#2, rehab_family#3, rehab_family#4, rehab_family#5, rehab_family#6, rehab_family#7, rehab_family#8, rehab_family#9: 1.556 (initial gains) -> 0.6504.
# Held-out rehab_family#0_holdout: 1.718 -> 0.8205.
# Knobs: k1, k2, k3, reach_pole; all other params as in dsmc_exp.yaml.
# Seed 1 of 0-2 (training J 0.6966, 0.6504, 0.7; held-out 0.8989, 0.8205, 0.8992), chosen by the held-out member's J
# (the tuner's validation); tested on S1, S2 and #v0-#v4 (docs/reproduction.md).
type: sliding_mode
description: DSMC with exponential term
params:
  law: dynamic
  alpha1: 20.0
  alpha2: 10.0
  gamma: 1.0
  k1: [780.8, 781.5, 25520.0, 5063.0, 77410.0]
  k2: [0.4959, 0.4964, 16.21, 3.216, 49.17]
  exponential: true
  k3: 1.367
  reach_pole: 195.8
  reach_share: 0.5
