# Paper scenario 1 (section 3): nominal plant, no disturbance, start at rest at zero.
# q_d(t) = [sin(t + π/5), sin(t + 2π/5), sin(t + 3π/5), sin(t + 4π/5), sin(t + 6π/5)]  [rad]
# The paper does not print the simulation length: 20 s (paper-notes.md).
name: paper_s1
description: "Paper scenario 1: unit sinusoids, nominal model, no disturbance"
duration: 20.0          # s
rate_hz: 1000.0         # control rate
plant_rate_hz: 5000.0   # plant integration rate (torque held between control ticks)
initial:
  q: [0.0, 0.0, 0.0, 0.0, 0.0]
  dq: [0.0, 0.0, 0.0, 0.0, 0.0]
reference:              # q_d = offset + amplitude * sin(omega * t + phase_pi * π)
  amplitude: 1.0
  omega: 1.0            # rad/s
  phase_pi: [0.2, 0.4, 0.6, 0.8, 1.2]
  offset: 0.0
plant:                  # model error of the plant against the controllers' nominal model
  length_scale: 1.0
  mass_scale: 1.0
  payload: 0.0          # kg at the hand
