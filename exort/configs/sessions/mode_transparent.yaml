# Elbow flexion in the transparent interaction mode (docs/modes.md). Mode parameters: angles in this file's
# units, the rest SI. Run with a simulated patient: exort run --fast --session mode_transparent --patient sim_moderate
name: mode_transparent
description: "Elbow flexion 20° -> 100°, transparent mode"
units: deg
home: {shoulder_flexion: 10, shoulder_abduction: 10, shoulder_rotation: 0, elbow_flexion: 30, forearm_pronation: 0}
exercises:
  - name: "Elbow flexion (transparent)"
    kind: point_to_point
    repetitions: 3
    rest: 1.0
    start: {elbow_flexion: 20}
    targets:
      - {posture: {elbow_flexion: 100}, hold: 1.0, duration: 2.5}
    mode: {name: transparent, damping: 0.1}
