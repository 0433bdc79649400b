# Adaptive DTSMC with the exponential term: K̂₁, K̂₂ from the ELM (10 ReLU neurons), starting at K₁, K₂.
# Actuator-aware reaching law (docs/controllers.md): boundary layer of slope reach_pole at σ = 0, the
# reaching term within reach_share of each drive's torque-rate limit, the exponent's cap derived from it.
# Surface α₁ = 2α₂ = 20 /s (ideal-motion time constants 50 and 100 ms), reach_pole = 3α₁; the gains are
# one scalar times M₁₁/M_ii (exort.research.tuning.joint_profiles), set by hand, not yet by `exort tune`.
# Units: α 1/s, K₁ rad/s³, K₂ (rad/s³)/(rad/s²)^½, reach_pole 1/s.
# The paper-protocol version (the printed surfaces and law) is configs/controllers/paper/adtsmc_exp.yaml.
type: sliding_mode
description: ADTSMC with exponential term
params:
  law: dynamic
  alpha1: 20.0
  alpha2: 10.0
  gamma: 1.3
  k1: [20.0, 20.02, 653.6, 129.7, 1983.0]
  k2: [20.0, 20.02, 653.6, 129.7, 1983.0]
  exponential: true
  k3: 1.866
  reach_pole: 60.0
  reach_share: 0.5
  gains: elm
  elm:
    neurons: 10
    seed: 7
    eta: 3.547
    dead_zone: 0.05
    leakage: 0.0
    sigma_cap: 30.0
    k1_min: [20.0, 20.02, 653.6, 129.7, 1983.0]
    k1_max: [243.4, 243.6, 7954.0, 1578.0, 24130.0]
    k2_min: [20.0, 20.02, 653.6, 129.7, 1983.0]
    k2_max: [243.4, 243.6, 7954.0, 1578.0, 24130.0]
