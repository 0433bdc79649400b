# Dynamic SMC: the law sets u̇ (u = ∫u̇, continuous); plain surface (γ = 1), no exponential term.
# Actuator-aware reaching law and surface as adtsmc_exp.yaml (α₁ = 2α₂ = 20 /s, reach_pole = 3α₁, the
# term within half of each drive's torque-rate limit); gains one scalar times M₁₁/M_ii (the tuner's shape).
# Units: α 1/s, K₁ rad/s³, K₂ (rad/s³)/(rad/s²)^½, reach_pole 1/s.
# The paper-protocol version is configs/controllers/paper/dsmc.yaml.
# Tuned by `exort tune` (exort.research.tuning): Optuna cmaes, seed 0, population 12, 5 generations, 61 evaluations (12 pruned); best trial 59.
# Objective J (CVaR of target margins, exort.research.robust) on rehab_family#0, rehab_family#1, rehab_family#2, rehab_family#3, rehab_family#4, rehab_family#5, rehab_family#6, rehab_family#7, rehab_family#8, rehab_family#9: 1.798 (initial gains) -> 0.6843.
# Held-out rehab_family#0_holdout: 2.088 -> 0.8906.
# Knobs: k1, k2, reach_pole; all other params as in dsmc.yaml.
# Seed 0 of 0-2 (training J 0.6843, 0.6951, 0.8559; held-out 0.8906, 0.9074, 1.133), chosen by the held-out member's J
# (the tuner's validation); tested on S1, S2 and #v0-#v4 (docs/reproduction.md).
type: sliding_mode
description: DSMC
params:
  law: dynamic
  alpha1: 20.0
  alpha2: 10.0
  gamma: 1.0
  k1: [622.6, 623.3, 20350.0, 4038.0, 61730.0]
  k2: [14.45, 14.47, 472.4, 93.73, 1433.0]
  reach_pole: 199.3
  reach_share: 0.5
