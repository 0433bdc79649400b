# The issue-16 scenario family: what a patient and the actuators do to the arm beyond the paper's cases.
# Members are drawn by exort.research.family from this file's ranges, seeded, so `rehab_family#3` is the same
# scenario everywhere. Training members #0..#9 (tuning sees these); held-out members #v0..#v4 from their own
# seed stream (validation only). Member K is of kind kinds[K % 5]; every member also draws a reference
# inside the human range of motion of configs/robot/exo5.yaml (position_limits less range_margin at each end,
# A·ω ≤ speed_share × velocity_limit) and starts on it.
#   exort compare rehab_family#3 --json out/f3.json      one member (rehab_family#v0: a held-out one)
#   exort tune rehab_family --controller NAME --validate rehab_family#v0
family: rehab_family
description: "Step loads, payload, model error, faster references, sensor noise and actuation delay"
seed: 16
members: 10             # training members #0..#9
validation: 5           # held-out members #v0..#v4
duration: 15.0          # s
rate_hz: 1000.0
plant_rate_hz: 5000.0
kinds: [step_load, payload, model_error, fast_reference, sensing]
reference:
  omega: [0.3, 1.5]         # rad/s, every kind but fast_reference
  fast_omega: [1.5, 3.0]    # rad/s, fast_reference
  range_margin: 0.1         # share of each joint's range kept clear at both ends
  speed_share: 0.9          # A·ω ≤ 0.9 × the joint's velocity limit
step_load:                  # step_load members: every joint gets one step
  torque: [1.0, 5.0]        # |N·m|, random sign
  start: [5.0, 12.0]        # s (snapped to the control period)
  spacing: 1.5              # s at least between two starts: each step's recovery (RECOVERY) is seen alone
payload: [0.0, 1.0]         # kg at the hand (payload members)
mass_scale: [0.7, 1.3]      # link masses ×, model_error members
length_scale: [0.8, 1.2]    # link lengths ×, model_error members
sensing:                    # sensing members
  noise_q: [5.0e-5, 2.0e-4]   # rad, σ of the position noise
  noise_dq: [1.0e-3, 4.0e-3]  # rad/s, σ of the velocity noise
  delay_cycles: [1, 2]        # control periods from a command to its action
