# PD + gravity compensation (baseline). Units: kp N·m/rad, kd N·m·s/rad.
# Gains: per joint, about a 10 Hz closed-loop bandwidth on the reflected inertia, critically damped.
type: pd_gravity
description: "PD + gravity compensation"
params:
  kp: [400.0, 400.0, 200.0, 200.0, 40.0]
  kd: [30.0, 30.0, 15.0, 15.0, 2.5]
