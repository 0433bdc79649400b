# Adaptive DTSMC with the exponential term: an ELM (10 ReLU neurons) adapts K̂₁, K̂₂ from K₁, K₂ and learns the
# lumped disturbance Δ̂ (disturbance_rate Γ ≤ reach_pole²/4, disturbance_leakage λ_d; docs/controllers.md).
# Actuator-aware reaching law (docs/controllers.md): boundary layer of slope reach_pole at σ = 0, the reaching
# term with Δ̂ within reach_share of each drive's torque-rate limit, the exponent's cap derived from it.
# Surface α₁ = 2α₂ = 20 /s (ideal-motion time constants 50 and 100 ms) and the printed γ = 1.3, not tuned.
# Shaped approach (the default, approach: shaped, shares 0.4 / 0.75): after a start off the reference the law
# tracks a time-optimal jerk-limited move onto it; Δ̂ is not learned during it.
# What Δ̂ and the gains each add: docs/reproduction.md, "Ablations". The gains are one scalar times M₁₁/M_ii
# (exort.research.knobs.joint_profiles), the shape the tuner keeps (knob_profiles).
# Units: α 1/s, K₁ rad/s³, K₂ (rad/s³)/(rad/s²)^½, reach_pole 1/s, Γ 1/s², λ_d 1/s.
# The paper-protocol version (the printed surfaces and law) is configs/controllers/paper/adtsmc_exp.yaml.
# Tuned by `exort tune` (exort.research.tuning): Optuna cmaes, seed 0, population 12, 14 generations,
# 169 evaluations (35 pruned); best trial 160. Start: the earlier tuning's gains with Γ = ½·reach_pole²/4.
# Objective J (CVaR of target margins, exort.research.robust) on rehab_family#0-#9: 0.5624 (start) -> 0.5599.
# Held-out rehab_family#0_holdout: 0.6437 -> 0.6382.
# Knobs: k1, k2, k3, reach_pole, elm.eta, elm.max_ratio, elm.disturbance_share (Γ / (reach_pole²/4)),
# elm.disturbance_leakage. Seed 0 of 0-2 (training J 0.5599, 0.5624, 0.5624; held-out 0.6382, 0.6437, 0.6437:
# seeds 1 and 2 found nothing better than the start), chosen by held-out J; validated on S1, S2 and
# rehab_family #v0-#v4, which the tuner never saw (bench/issue16_targets.py).
type: sliding_mode
description: ADTSMC with exponential term
params:
  law: dynamic
  alpha1: 20.0
  alpha2: 10.0
  gamma: 1.3
  k1: [354.7, 355.2, 11590.0, 2301.0, 35190.0]
  k2: [24.34, 24.36, 795.1, 157.8, 2413.0]
  exponential: true
  k3: 1.854
  reach_pole: 197.3
  reach_share: 0.5
  gains: elm
  elm:
    neurons: 10
    seed: 7
    eta: 0.2753
    dead_zone: 0.05
    leakage: 0.0
    sigma_cap: 30.0
    disturbance_rate: 9369.0
    disturbance_leakage: 0.9866
    k1_min: [354.7, 355.2, 11590.0, 2301.0, 35190.0]
    k1_max: [3978.0, 3984.0, 130000.0, 25810.0, 394700.0]
    k2_min: [24.34, 24.36, 795.1, 157.8, 2413.0]
    k2_max: [273.0, 273.2, 8917.0, 1770.0, 27060.0]
