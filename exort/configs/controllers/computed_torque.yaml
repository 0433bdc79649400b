# Computed-torque PD (baseline). Units: kp 1/s², kd 1/s (the error dynamics ë + kd ė + kp e = 0).
# ωn = 20 rad/s, ζ = 1: kp = ωn², kd = 2ωn.
type: computed_torque
description: "Computed torque (inverse dynamics) PD"
params:
  kp: 400.0
  kd: 40.0
  friction_compensation: true
