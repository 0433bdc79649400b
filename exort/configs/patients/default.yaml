# Default patient profile: an adult in upper-limb rehabilitation (e.g. after stroke) with a moderately
# reduced active range of motion and conservative movement speeds. A clinician adapts this per patient.
# Ranges lie within the exo5's mechanical limits (configs/robot/exo5.yaml).
name: default
description: "Adult, moderately reduced shoulder range, conservative speeds"
units: deg            # deg, deg/s, deg/s², deg/s³
speed_scale: 0.8      # every move plays at 0.8x the limits below (v·0.8, a·0.64, j·0.51)
rest:                 # arm resting in the exoskeleton: the simulator starts here
  shoulder_flexion: 10
  shoulder_abduction: 10
  shoulder_rotation: 0
  elbow_flexion: 30
  forearm_pronation: 0
joints:
  shoulder_flexion:   {range: [-20, 120], max_velocity: 60, max_acceleration: 120, max_jerk: 600}
  shoulder_abduction: {range: [0, 90],    max_velocity: 60, max_acceleration: 120, max_jerk: 600}
  shoulder_rotation:  {range: [-45, 45],  max_velocity: 60, max_acceleration: 120, max_jerk: 600}
  elbow_flexion:      {range: [10, 130],  max_velocity: 90, max_acceleration: 180, max_jerk: 900}
  forearm_pronation:  {range: [-60, 60],  max_velocity: 90, max_acceleration: 180, max_jerk: 900}
max_interaction_torque: 15   # N·m per joint the person may put on the robot: the interaction monitors' bound
