# Shoulder flexion/extension in the sagittal plane, elbow slightly flexed (the default session).
# Warm-up swing, then forward flexion with holds, then extension behind the body.
name: shoulder_flexion
description: "Shoulder flexion/extension: pendulum warm-up, flexion to 90° with holds, extension"
units: deg
home: {shoulder_flexion: 10, shoulder_abduction: 10, shoulder_rotation: 0, elbow_flexion: 20, forearm_pronation: 0}
exercises:
  - name: "Pendulum warm-up"
    kind: cyclic
    repetitions: 3
    center: {shoulder_flexion: 25}
    amplitude: {shoulder_flexion: 20}
    period: 6.0
  - name: "Forward flexion to 90°"
    kind: point_to_point
    repetitions: 4
    rest: 2.0
    start: {shoulder_flexion: 10}
    targets:
      - {posture: {shoulder_flexion: 90}, hold: 2.0}
  - name: "Extension"
    kind: point_to_point
    repetitions: 3
    rest: 1.5
    speed: 0.7
    start: {shoulder_flexion: 10}
    targets:
      - {posture: {shoulder_flexion: -15}, hold: 1.5}
