# Elbow flexion/extension and forearm pronation/supination, upper arm resting beside the trunk.
name: elbow_forearm
description: "Elbow flexion with holds, forearm pronation/supination, then both together"
units: deg
home: {shoulder_flexion: 10, shoulder_abduction: 10, shoulder_rotation: 0, elbow_flexion: 30, forearm_pronation: 0}
exercises:
  - name: "Elbow flexion to 110°"
    kind: point_to_point
    repetitions: 5
    rest: 1.5
    start: {elbow_flexion: 20}
    targets:
      - {posture: {elbow_flexion: 110}, hold: 1.5, duration: 2.5}
  - name: "Forearm pronation/supination"
    kind: cyclic
    repetitions: 4
    center: {elbow_flexion: 90, forearm_pronation: 0}
    amplitude: {forearm_pronation: 45}
    period: 5.0
  - name: "Elbow flexion with supination"
    kind: point_to_point
    repetitions: 3
    rest: 2.0
    speed: 0.8
    start: {elbow_flexion: 30, forearm_pronation: 30}
    targets:
      - {posture: {elbow_flexion: 100, forearm_pronation: -40}, hold: 1.0}
