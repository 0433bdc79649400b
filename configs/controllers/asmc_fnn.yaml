# ASMC with FNN: adaptive SMC whose lumped uncertainty is learned by a per-joint fuzzy neural network
# (Gaussian memberships, product rules, adaptive consequents); the idea of the paper's reference [27],
# Mushage, Chedjou & Kyamakya, Nonlinear Dynamics 2017 (design in exort/controllers/fnn.py).
# Units: α₁, k_s 1/s; k_r, θ_max rad/s²; Γ (gamma_w) (rad/s²)/(rad/s)/s; φ rad/s.
type: fnn
description: "ASMC with FNN [27]"
params:
  alpha1: 1.5
  k_s: 2.0
  k_r: 9.5
  phi: 0.05
  gamma_w: 50.0
  leakage: 0.01
  theta_max: [50.0, 50.0, 1600.0, 320.0, 5000.0]
