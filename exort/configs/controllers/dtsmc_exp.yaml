# Dynamic terminal SMC with the exponential term: σ = ṡ + α₂|s|^γ sign(s), γ = 1.3.
# Actuator-aware reaching law and surface as adtsmc_exp.yaml (α₁ = 2α₂ = 20 /s, reach_pole = 3α₁, the
# term within half of each drive's torque-rate limit); gains one scalar times M₁₁/M_ii (the tuner's shape).
# Units: α 1/s, K₁ rad/s³, K₂ (rad/s³)/(rad/s²)^½, reach_pole 1/s.
# The paper-protocol version is configs/controllers/paper/dtsmc_exp.yaml.
# Tuned by `exort tune` (exort.research.tuning): Optuna cmaes, seed 1, population 12, 7 generations, 85 evaluations (17 pruned); best trial 79.
# Objective J (CVaR of target margins, exort.research.robust) on rehab_family#0, rehab_family#1, rehab_family#2, rehab_family#3, rehab_family#4, rehab_family#5, rehab_family#6, rehab_family#7, rehab_family#8, rehab_family#9: 1.448 (initial gains) -> 0.6502.
# Held-out rehab_family#0_holdout: 1.533 -> 0.8018.
# Knobs: k1, k2, k3, reach_pole; all other params as in dtsmc_exp.yaml.
# Seed 1 of 0-2 (training J 0.6538, 0.6502, 0.6635; held-out 0.8081, 0.8018, 0.8223), chosen by the held-out member's J
# (the tuner's validation); tested on S1, S2 and #v0-#v4 (docs/reproduction.md).
type: sliding_mode
description: DTSMC with exponential term
params:
  law: dynamic
  alpha1: 20.0
  alpha2: 10.0
  gamma: 1.3
  k1: [1108.0, 1109.0, 36220.0, 7187.0, 109900.0]
  k2: [54.54, 54.59, 1782.0, 353.7, 5407.0]
  exponential: true
  k3: 1.625
  reach_pole: 199.2
  reach_share: 0.5
