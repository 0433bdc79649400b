# Classical SMC (the paper's first row): s = ė + α₁e, u = M(q̈_d − α₁ė − K₁sign(s) − K₂|s|^½ sign(s)) + h + f.
# The law sets u directly, so u switches with sign(s) (chattering). Units: α₁ 1/s, K₁ rad/s², K₂ (rad/s²)/(rad/s)^½.
# α₁ is the paper's; K₁, K₂ started from the paper's shared values (9.5, 7.1: it prints no SMC-specific gains) and were tuned:
# Tuned by `exort tune` (exort.research.tuning): differential evolution, seed 0, population 12, 6 generations, 84 evaluations.
# Objective J (exort.research.tuning docstring) on paper_s1, paper_s2: 1000 (initial gains) -> 17.93.
# Held-out paper_s1_holdout: 9.069 -> 10.6.
# Knobs: k1, k2; all other params as in smc.yaml.
type: sliding_mode
description: SMC
params:
  law: static
  alpha1: 1.5
  k1: [0.5362, 0.5366, 17.52, 3.477, 53.17]
  k2: [6.973, 6.979, 227.9, 45.22, 691.4]
