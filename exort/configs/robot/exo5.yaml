# exo5 actuators and limits. Joint order = the order of this list = the order of every state vector.
# Units: rad, rad/s, N·m, N·m/s, N·m·s/rad, kg·m². Mechanical limits must equal the URDF's <limit> tags.
# Actuators: brushless motor + 100:1 (shoulder/elbow) or 50:1 (forearm) strain-wave gear.
#   armature = rotor inertia × ratio² (e.g. 3.0e-6 kg·m² × 100² = 0.030).
#   peak torque = gear's repeated peak; continuous = its rated torque (thermal limit, i²t budget in safety).
urdf: exo5.urdf
hand_frame: hand
gravity: [0.0, 0.0, -9.81]
coulomb_velocity: 0.01           # rad/s: Coulomb friction is tau_c * tanh(dq / coulomb_velocity)
joints:
  - name: shoulder_flexion
    position_limits: [-0.87, 2.97]    # -50° .. 170°
    velocity_limit: 3.0
    torque_peak: 60.0
    torque_continuous: 25.0
    torque_rate_limit: 2000.0
    armature: 0.030
    viscous_friction: 0.50
    coulomb_friction: 0.60
    brake_torque: 80.0
  - name: shoulder_abduction
    position_limits: [-0.52, 2.62]    # -30° .. 150°
    velocity_limit: 3.0
    torque_peak: 60.0
    torque_continuous: 25.0
    torque_rate_limit: 2000.0
    armature: 0.030
    viscous_friction: 0.50
    coulomb_friction: 0.60
    brake_torque: 80.0
  - name: shoulder_rotation
    position_limits: [-1.40, 1.40]    # ±80°
    velocity_limit: 3.0
    torque_peak: 30.0
    torque_continuous: 12.0
    torque_rate_limit: 1500.0
    armature: 0.020
    viscous_friction: 0.30
    coulomb_friction: 0.40
    brake_torque: 40.0
  - name: elbow_flexion
    position_limits: [0.0, 2.53]      # 0° .. 145°
    velocity_limit: 3.5
    torque_peak: 40.0
    torque_continuous: 15.0
    torque_rate_limit: 1500.0
    armature: 0.020
    viscous_friction: 0.30
    coulomb_friction: 0.40
    brake_torque: 50.0
  - name: forearm_pronation
    position_limits: [-1.40, 1.40]    # ±80°
    velocity_limit: 4.0
    torque_peak: 10.0
    torque_continuous: 4.0
    torque_rate_limit: 800.0
    armature: 0.008
    viscous_friction: 0.10
    coulomb_friction: 0.15
    brake_torque: 15.0
