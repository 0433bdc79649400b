# Elbow flexion in the weight_support interaction mode (docs/modes.md). Mode parameters: angles in this file's
# units, the rest SI. Run with a simulated patient: exort run --fast --session mode_weight_support --patient sim_moderate
name: mode_weight_support
description: "Elbow flexion 20° -> 100°, weight_support mode"
units: deg
home: {shoulder_flexion: 10, shoulder_abduction: 10, shoulder_rotation: 0, elbow_flexion: 30, forearm_pronation: 0}
exercises:
  - name: "Elbow flexion (weight_support)"
    kind: point_to_point
    repetitions: 3
    rest: 1.0
    start: {elbow_flexion: 20}
    targets:
      - {posture: {elbow_flexion: 100}, hold: 1.0, duration: 2.5}
    mode: {name: weight_support, fraction: 50, damping: 5}
