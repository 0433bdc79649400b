# Classical SMC (the paper's first row): s = ė + α₁e, u = M(q̈_d − α₁ė − K₁sign(s) − K₂|s|^½ sign(s)) + h + f.
# The law sets u directly, so u switches with sign(s) (chattering). Units: α₁ 1/s, K₁ rad/s², K₂ (rad/s²)/(rad/s)^½.
# α₁ = 5.455 /s: the ideal motion ė = −α₁e has the floor of the dynamic rows' γ = 1 surface α₁ = 2α₂ = 20 /s
# (e₀²/(2α₁) = e₀²(c₁/(2c₀) + 1/(2c₁)), c₁ = 30, c₀ = 200; exort.controllers.design). K₁, K₂ started from the
# earlier gains scaled to that α₁ (design.scaled_params) and were tuned; no gains found pass the family:
# Tuned by `exort tune` (exort.research.tuning): Optuna cmaes, seed 2, population 12, 4 generations, 49 evaluations (17 pruned); best trial 41.
# Objective J (CVaR of target margins, exort.research.robust) on rehab_family#0, rehab_family#1, rehab_family#2, rehab_family#3, rehab_family#4, rehab_family#5, rehab_family#6, rehab_family#7, rehab_family#8, rehab_family#9: 1008 (initial gains) -> 1000.
# Held-out rehab_family#0_holdout: 1010 -> 1003.
# Knobs: k1, k2; all other params as in smc.yaml.
# Seed 2 of 0-2 (training J 1002, 1002, 1000; held-out 1005, 1010, 1003), chosen by the held-out member's J
# (the tuner's validation); tested on S1, S2 and #v0-#v4 (docs/reproduction.md).
type: sliding_mode
description: SMC
params:
  law: static
  alpha1: 5.455
  k1: [1.539, 1.54, 50.28, 9.978, 152.6]
  k2: [12.38, 12.39, 404.5, 80.28, 1227.0]
