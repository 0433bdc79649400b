# ASMC with FNN: adaptive SMC whose lumped uncertainty is learned by a per-joint fuzzy neural network
# (Gaussian memberships, product rules, adaptive consequents); the idea of the paper's reference [27],
# Mushage, Chedjou & Kyamakya, Nonlinear Dynamics 2017 (design in exort/controllers/fnn.py).
# Units: α₁, k_s 1/s; k_r, θ_max rad/s²; Γ (gamma_w) (rad/s²)/(rad/s)/s; φ rad/s.
# Tuned by `exort tune` (exort.research.tuning): differential evolution, seed 0, population 12, 6 generations, 84 evaluations.
# Objective J (exort.research.tuning docstring) on paper_s1, paper_s2: 1000 (initial gains) -> 2.383.
# Held-out paper_s1_holdout: 5.143 -> 2.795.
# Knobs: k_s, k_r, gamma_w; all other params as in asmc_fnn.yaml.
type: fnn
description: ASMC with FNN [27]
params:
  alpha1: 1.5
  k_s: 246.8
  k_r: [0.5622, 0.5627, 18.37, 3.646, 55.75]
  phi: 0.05
  gamma_w: [25.7, 25.72, 839.7, 166.6, 2548.0]
  leakage: 0.01
  theta_max: [50.0, 50.0, 1600.0, 320.0, 5000.0]
