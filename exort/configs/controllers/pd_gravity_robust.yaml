# PD + gravity compensation tuned with the ADTSMC's objective and budget (issue 16's fair protocol); the
# baseline of the targets stays pd_gravity.yaml. Units: kp N·m/rad, kd N·m·s/rad.
# Tuned by `exort tune` (exort.research.tuning): Optuna cmaes, seed 0, population 12, 4 generations, 49 evaluations (16 pruned); best trial 48.
# Objective J (CVaR of target margins, exort.research.robust) on rehab_family#0, rehab_family#1, rehab_family#2, rehab_family#3, rehab_family#4, rehab_family#5, rehab_family#6, rehab_family#7, rehab_family#8, rehab_family#9: 2 (initial gains) -> 0.3012.
# Held-out rehab_family#0_holdout: 2 -> 1.915.
# Knobs: kp, kd; all other params as in pd_gravity.yaml. 49 evaluations, at least 20 per knob as adtsmc_exp's 121
# for 6. Seed 0 of 0-2 (J 0.3012, 0.3429, 0.3202), chosen by training J (docs/reproduction.md).
type: pd_gravity
description: PD + gravity compensation, robust-tuned
params:
  kp: [1584.0, 1584.0, 791.8, 791.8, 158.4]
  kd: [27.8, 27.8, 13.9, 13.9, 2.316]
