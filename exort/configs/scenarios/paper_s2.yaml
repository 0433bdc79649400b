# Paper scenario 2 (section 3): large initial errors, disturbance from t = 5 s, arm lengths +20 %.
# q_d(t) = 3 · [sin(0.8t + π/5), sin(0.8t + 2π/5), sin(0.8t + 3π/5), sin(0.8t + 4π/5), sin(0.8t + 6π/5)]
# f(t) = 5 · [sin(3t), sin(3t + 2π/5), sin(3t + 3π/5), sin(3t + 4π/5), sin(3t + 6π/5)] · step(t − 5)
# f enters as in the paper's eq. 1 (M q̈ + C q̇ + g + f = τ), i.e. the plant sees −f.
# 3 rad amplitudes are outside a human's range of motion: a simulator-only research case.
name: paper_s2
description: "Paper scenario 2: 3 rad sinusoids, large initial error, disturbance after 5 s, arm +20 %"
duration: 20.0
rate_hz: 1000.0
plant_rate_hz: 5000.0
initial:
  q: [0.8, 0.8, -2.0, -2.0, 0.2]
  dq: [-0.8, -0.8, 2.0, 2.0, -0.2]
reference:
  amplitude: 3.0
  omega: 0.8
  phase_pi: [0.2, 0.4, 0.6, 0.8, 1.2]
  offset: 0.0
disturbance:
  amplitude: 5.0        # N·m
  omega: 3.0            # rad/s
  phase_pi: [0.0, 0.4, 0.6, 0.8, 1.2]
  start: 5.0            # s
plant:
  length_scale: 1.2     # arm lengths +20 % (link lengths and centres of mass)
  mass_scale: 1.0
  payload: 0.0
