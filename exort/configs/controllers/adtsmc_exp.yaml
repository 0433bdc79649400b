# Adaptive DTSMC with the exponential term: K̂₁, K̂₂ from the ELM (10 ReLU neurons), starting at K₁, K₂.
# Actuator-aware reaching law (docs/controllers.md): boundary layer of slope reach_pole at σ = 0, the
# reaching term within reach_share of each drive's torque-rate limit, the exponent's cap derived from it.
# Surface α₁ = 2α₂ = 20 /s (ideal-motion time constants 50 and 100 ms) and the printed γ = 1.3, not tuned.
# Shaped approach (the default, approach: shaped, shares 0.4 / 0.75): after a start off the reference the law
# tracks a time-optimal jerk-limited move onto it (S1 / S2 ISE 0.360 / 8.74; 0.420 / 12.6 with approach: none).
# γ = 1 meets the same targets with smaller tails on the payload and model-error members, but with the
# approach it is worse on S1 (0.384) and after a step load (#5 PEAK_E5 0.112 against 0.098 rad), and J is
# within 1 % (0.6534 against 0.6496); both pass the vcan VM's closed loop (docs/reproduction.md, "Ablations").
# The gains are one scalar times M₁₁/M_ii (exort.research.tuning.joint_profiles), the shape the tuner keeps
# (knob_profiles); they were tuned at γ = 1 (below), and at γ = 1.3 score J 0.6496 on the same members.
# Units: α 1/s, K₁ rad/s³, K₂ (rad/s³)/(rad/s²)^½, reach_pole 1/s.
# The paper-protocol version (the printed surfaces and law) is configs/controllers/paper/adtsmc_exp.yaml.
# Tuned by `exort tune` (exort.research.tuning): Optuna cmaes, seed 1, population 12, 10 generations, 121 evaluations (34 pruned); best trial 56.
# Objective J (CVaR of target margins, exort.research.robust) on rehab_family#0, rehab_family#1, rehab_family#2, rehab_family#3, rehab_family#4, rehab_family#5, rehab_family#6, rehab_family#7, rehab_family#8, rehab_family#9: 0.71 (initial gains) -> 0.6534.
# Held-out rehab_family#0_holdout: 0.9192 -> 0.827.
# Knobs: k1, k2, k3, reach_pole, elm.eta, elm.max_ratio; all other params as in adtsmc_exp.yaml.
# Seed 1 of 0-2 (J 0.6587, 0.6534, 0.6566), chosen by training J; validated on S1, S2 and rehab_family
# #v0-#v4, which the tuner never saw (bench/issue16_targets.py, docs/reproduction.md).
type: sliding_mode
description: ADTSMC with exponential term
params:
  law: dynamic
  alpha1: 20.0
  alpha2: 10.0
  gamma: 1.3
  k1: [594.0, 594.5, 19410.0, 3852.0, 58900.0]
  k2: [128.3, 128.4, 4192.0, 831.9, 12720.0]
  exponential: true
  k3: 1.493
  reach_pole: 197.5
  reach_share: 0.5
  gains: elm
  elm:
    neurons: 10
    seed: 7
    eta: 865.8
    dead_zone: 0.05
    leakage: 0.0
    sigma_cap: 30.0
    k1_min: [594.0, 594.5, 19410.0, 3852.0, 58900.0]
    k1_max: [1479.0, 1480.0, 48340.0, 9592.0, 146700.0]
    k2_min: [128.3, 128.4, 4192.0, 831.9, 12720.0]
    k2_max: [319.5, 319.7, 10440.0, 2072.0, 31680.0]
