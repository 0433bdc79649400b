# Activity of daily living: bring a cup from the table to the mouth and back (multi-joint).
# Waypoints are passed smoothly (blend) unless they have a hold.
name: reach_to_mouth
description: "ADL: reach for a cup, bring it to the mouth, put it back"
units: deg
home: {shoulder_flexion: 10, shoulder_abduction: 10, shoulder_rotation: 0, elbow_flexion: 30, forearm_pronation: 0}
exercises:
  - name: "Reach to mouth"
    kind: waypoints
    repetitions: 4
    rest: 2.0
    speed: 0.8
    blend: 0.4
    waypoints:
      - posture: {shoulder_flexion: 15, shoulder_abduction: 10, shoulder_rotation: 0, elbow_flexion: 80, forearm_pronation: 0}   # hand on the table
      - posture: {shoulder_flexion: 45, shoulder_abduction: 15, shoulder_rotation: -10, elbow_flexion: 45, forearm_pronation: -20}  # reach to the cup
        hold: 1.0                                                                                                                   # grasp
      - posture: {shoulder_flexion: 40, shoulder_abduction: 20, shoulder_rotation: 0, elbow_flexion: 85, forearm_pronation: 10}    # lift
      - posture: {shoulder_flexion: 35, shoulder_abduction: 30, shoulder_rotation: 20, elbow_flexion: 120, forearm_pronation: 40}  # at the mouth
        hold: 1.5                                                                                                                   # drink
      - posture: {shoulder_flexion: 45, shoulder_abduction: 15, shoulder_rotation: -10, elbow_flexion: 45, forearm_pronation: -20}  # cup back on the table
        hold: 0.5
