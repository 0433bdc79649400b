# Classical SMC (the paper's first row): s = ė + α₁e, u = M(q̈_d − α₁ė − K₁sign(s) − K₂|s|^½ sign(s)) + h + f.
# The law sets u directly, so u switches with sign(s) (chattering). Units: α₁ 1/s, K₁ rad/s², K₂ (rad/s²)/(rad/s)^½.
# α₁, K₁, K₂: the paper's shared parameters (it does not print SMC-specific gains).
type: sliding_mode
description: "SMC"
params:
  law: static
  alpha1: 1.5
  k1: 9.5
  k2: 7.1
