# Elbow flexion in the active_assisted interaction mode (docs/modes.md). Mode parameters: angles in this file's
# units, the rest SI. Run with a simulated patient: exort run --fast --session mode_active_assisted --patient sim_moderate
name: mode_active_assisted
description: "Elbow flexion 20° -> 100°, active_assisted mode"
units: deg
home: {shoulder_flexion: 10, shoulder_abduction: 10, shoulder_rotation: 0, elbow_flexion: 30, forearm_pronation: 0}
exercises:
  - name: "Elbow flexion (active_assisted)"
    kind: point_to_point
    repetitions: 3
    rest: 1.0
    start: {elbow_flexion: 20}
    targets:
      - {posture: {elbow_flexion: 100}, hold: 1.0, duration: 2.5}
    mode: {name: active_assisted, tunnel: 3, forgetting: 0.85, learning: 2000}
