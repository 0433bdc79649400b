# Computed-torque PD (baseline). Units: kp 1/s², kd 1/s (the error dynamics ë + kd ė + kp e = 0).
# Started from ωn = 20 rad/s, ζ = 1 (kp 400, kd 40), which fails the family; tuned:
# Tuned by `exort tune` (exort.research.tuning): Optuna cmaes, seed 1, population 12, 4 generations, 49 evaluations (14 pruned); best trial 40.
# Objective J (CVaR of target margins, exort.research.robust) on rehab_family#0, rehab_family#1, rehab_family#2, rehab_family#3, rehab_family#4, rehab_family#5, rehab_family#6, rehab_family#7, rehab_family#8, rehab_family#9: 1000 (initial gains) -> 4.108.
# Held-out rehab_family#0_holdout: 1001 -> 5.616.
# Knobs: kp, kd; all other params as in computed_torque.yaml.
# Seed 1 of 0-2 (training J 2.661, 4.108, 1.429; held-out 23.45, 5.616, 28.48), chosen by the held-out member's J
# (the tuner's validation); tested on S1, S2 and #v0-#v4 (docs/reproduction.md).
type: computed_torque
description: Computed torque (inverse dynamics) PD
params:
  kp: 2446.0
  kd: 23.9
  friction_compensation: true
