# ASMC with FNN: adaptive SMC whose lumped uncertainty is learned by a per-joint fuzzy neural network
# (Gaussian memberships, product rules, adaptive consequents); the idea of the paper's reference [27],
# Mushage, Chedjou & Kyamakya, Nonlinear Dynamics 2017 (design in exort/controllers/fnn.py).
# Units: α₁, k_s 1/s; k_r, θ_max rad/s²; Γ (gamma_w) (rad/s²)/(rad/s)/s; φ rad/s.
# α₁ = 5.455 /s: the floor of the dynamic rows' γ = 1 surface α₁ = 2α₂ = 20 /s, as smc.yaml; k_s, k_r started
# from the earlier gains scaled to that α₁ (design.scaled_params) and were tuned:
# Tuned by `exort tune` (exort.research.tuning): Optuna cmaes, seed 0, population 12, 5 generations, 61 evaluations (16 pruned); best trial 57.
# Objective J (CVaR of target margins, exort.research.robust) on rehab_family#0, rehab_family#1, rehab_family#2, rehab_family#3, rehab_family#4, rehab_family#5, rehab_family#6, rehab_family#7, rehab_family#8, rehab_family#9: 2.962e+04 (initial gains) -> 0.3822.
# Held-out rehab_family#0_holdout: 3473 -> 0.3146.
# Knobs: k_s, k_r, gamma_w; all other params as in asmc_fnn.yaml.
# Seed 0 of 0-2 (training J 0.3822, 1.601, 0.5435; held-out 0.3146, 11.15, 1.162), chosen by the held-out member's J
# (the tuner's validation); tested on S1, S2 and #v0-#v4 (docs/reproduction.md).
type: fnn
description: ASMC with FNN [27]
params:
  alpha1: 5.455
  k_s: 149.7
  k_r: [0.05046, 0.05051, 1.649, 0.3273, 5.004]
  phi: 0.05
  gamma_w: [2211.0, 2213.0, 72250.0, 14330.0, 219200.0]
  leakage: 0.01
  theta_max: [50.0, 50.0, 1600.0, 320.0, 5000.0]
