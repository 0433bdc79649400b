# Adaptive DTSMC with the exponential term: K̂₁, K̂₂ from the ELM (10 ReLU neurons), starting at K₁, K₂.
# Actuator-aware reaching law (docs/controllers.md): boundary layer of slope reach_pole at σ = 0, the
# reaching term within reach_share of each drive's torque-rate limit, the exponent's cap derived from it.
# Surface α₁ = 2α₂ = 20 /s (ideal-motion time constants 50 and 100 ms) and γ = 1, not tuned: of the paper's
# γ ∈ {0.6, 1, 1.3} (bench/issue16_targets.py), γ = 1 alone brings every step load back within 0.005 rad in
# 1 s (#5: 0.47 s; 1.77 s at the printed 1.3) and cuts S2's ISE by a third (12.6 -> 8.1). The gains are one scalar
# times M₁₁/M_ii (exort.research.tuning.joint_profiles), the shape the tuner keeps (knob_profiles).
# Units: α 1/s, K₁ rad/s³, K₂ (rad/s³)/(rad/s²)^½, reach_pole 1/s.
# The paper-protocol version (the printed surfaces and law) is configs/controllers/paper/adtsmc_exp.yaml.
# Tuned by `exort tune rehab_family#0 … #4 --objective cvar --population 12 --generations 9 --seed 2`
# (exort.research.robust): the best after generation 3 of 9 (48 of 120 evaluations; the search was
# stopped by the time budget). Objective J 1.643 (the hand-set gains) -> 0.6206 on the training members.
# Validated on S1, S2 and rehab_family #5-#9, #v0-#v4, which the tuner never saw (docs/reproduction.md).
type: sliding_mode
description: ADTSMC with exponential term
params:
  law: dynamic
  alpha1: 20.0
  alpha2: 10.0
  gamma: 1.0
  k1: [7.903, 7.909, 258.2, 51.25, 783.6]
  k2: [286.9, 287.1, 9374.0, 1860.0, 28440.0]
  exponential: true
  k3: 2.558
  reach_pole: 174.4
  reach_share: 0.5
  gains: elm
  elm:
    neurons: 10
    seed: 7
    eta: 458.8
    dead_zone: 0.05
    leakage: 0.0
    sigma_cap: 30.0
    k1_min: [7.903, 7.909, 258.2, 51.25, 783.6]
    k1_max: [12.14, 12.15, 396.6, 78.71, 1204.0]
    k2_min: [286.9, 287.1, 9374.0, 1860.0, 28440.0]
    k2_max: [440.6, 440.9, 14400.0, 2857.0, 43680.0]
