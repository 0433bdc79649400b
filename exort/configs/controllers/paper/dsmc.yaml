# Dynamic SMC: the law sets u̇ (u = ∫u̇, continuous); plain surface (γ = 1), no exponential term.
# Units: α 1/s, K₁ rad/s³, K₂ (rad/s³)/(rad/s²)^½. α from the paper; K started from its initial values (9.5, 7.1) and were tuned:
# Tuned by `exort tune` (exort.research.tuning): differential evolution, seed 0, population 12, 6 generations, 84 evaluations.
# Objective J (exort.research.tuning docstring) on paper_s1, paper_s2: 1000 (initial gains) -> 10.88.
# Held-out paper_s1_holdout: 429.2 -> 11.71.
# Knobs: k1, k2; all other params as in dsmc.yaml.
type: sliding_mode
description: DSMC
params:
  law: dynamic
  bounded: false         # the printed sign law, unbounded (the paper protocol)
  alpha1: 1.5
  alpha2: 0.75
  gamma: 1.0
  k1: [18.27, 18.29, 597.1, 118.5, 1812.0]
  k2: [64.05, 64.1, 2093.0, 415.3, 6351.0]
