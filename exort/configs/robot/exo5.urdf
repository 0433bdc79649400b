<?xml version="1.0"?>
<!--
  exo5: a 5-DOF upper-limb rehabilitation exoskeleton with the right arm of a 75 kg, 1.75 m adult.

  Frame: base_link at the shoulder's centre of rotation, x forward, y to the subject's left, z up.
  At q = 0 the arm hangs straight down along -z, elbow extended, palm facing the thigh.

  Human segments: Winter, D. A. (2009) "Biomechanics and Motor Control of Human Movement", 4th ed.,
  Table 4.1 (segment data after Dempster 1955), for body mass M = 75 kg and height H = 1.75 m:
    upper arm: mass 0.028 M = 2.100 kg, length 0.186 H = 0.3255 m, COM 0.436 L = 0.1419 m from the
               shoulder, radius of gyration about the COM 0.322 L -> I_transverse = m (0.322 L)^2 = 0.02307
    forearm:   mass 0.016 M = 1.200 kg, length 0.146 H = 0.2555 m, COM 0.430 L = 0.1099 m from the elbow,
               Rg 0.303 L -> I_transverse = 0.00719
    hand:      mass 0.006 M = 0.450 kg, length 0.108 H = 0.1890 m, COM 0.506 L = 0.0956 m from the wrist,
               Rg 0.297 L -> I_transverse = 0.00142
  Long-axis inertias (not in the table) are a solid cylinder, 0.5 m r^2, with r = 45/35/30 mm.

  Exoskeleton links: aluminium structure and the actuators of the next joint, lumped per link
  (1.2, 1.0, 1.5, 0.8 and 0.5 kg), in the range of published shoulder-elbow exoskeletons
  (ANYexo, Harmony, ArmeoPower: 4-6 kg on the arm).

  Limits here are the mechanical ones and must equal configs/robot/exo5.yaml (exort.model checks it).
  Armature (reflected rotor inertia) and friction are in exo5.yaml: URDF cannot carry armature.
-->
<robot name="exo5">
  <link name="base_link">
    <inertial><mass value="5.0"/><origin xyz="0 0.15 0.05"/><inertia ixx="0.05" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>

  <!-- 1: shoulder flexion (+) / extension (-), about the lateral axis -->
  <joint name="shoulder_flexion" type="revolute">
    <parent link="base_link"/><child link="shoulder_yoke"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-0.87" upper="2.97" effort="60" velocity="3.0"/>
  </joint>
  <link name="shoulder_yoke">
    <inertial><mass value="1.2"/><origin xyz="0 -0.06 0.04"/>
      <inertia ixx="0.0040" iyy="0.0030" izz="0.0040" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>

  <!-- 2: shoulder abduction (+) / adduction (-), about the forward axis -->
  <joint name="shoulder_abduction" type="revolute">
    <parent link="shoulder_yoke"/><child link="shoulder_arc"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-0.52" upper="2.62" effort="60" velocity="3.0"/>
  </joint>
  <link name="shoulder_arc">
    <inertial><mass value="1.0"/><origin xyz="0 -0.04 -0.02"/>
      <inertia ixx="0.0030" iyy="0.0025" izz="0.0030" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>

  <!-- 3: shoulder internal (+) / external (-) rotation, about the upper arm's long axis -->
  <joint name="shoulder_rotation" type="revolute">
    <parent link="shoulder_arc"/><child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.40" upper="1.40" effort="30" velocity="3.0"/>
  </joint>
  <link name="upper_arm">
    <!-- exoskeleton upper-arm link with the elbow actuator: 1.5 kg -->
    <inertial><mass value="1.5"/><origin xyz="0 -0.03 -0.18"/>
      <inertia ixx="0.0150" iyy="0.0150" izz="0.0020" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="upper_arm_human_mount" type="fixed">
    <parent link="upper_arm"/><child link="upper_arm_human"/><origin xyz="0 0 0"/>
  </joint>
  <link name="upper_arm_human">
    <inertial><mass value="2.100"/><origin xyz="0 0 -0.1419"/>
      <inertia ixx="0.02307" iyy="0.02307" izz="0.00213" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>

  <!-- 4: elbow flexion (+) / extension (-) -->
  <joint name="elbow_flexion" type="revolute">
    <parent link="upper_arm"/><child link="forearm_exo"/>
    <origin xyz="0 0 -0.3255" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="2.53" effort="40" velocity="3.5"/>
  </joint>
  <link name="forearm_exo">
    <!-- exoskeleton forearm link with the pronation actuator: 0.8 kg -->
    <inertial><mass value="0.8"/><origin xyz="0 -0.03 -0.10"/>
      <inertia ixx="0.0030" iyy="0.0030" izz="0.0008" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>

  <!-- 5: forearm pronation (+) / supination (-), about the forearm's long axis -->
  <joint name="forearm_pronation" type="revolute">
    <parent link="forearm_exo"/><child link="forearm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.40" upper="1.40" effort="10" velocity="4.0"/>
  </joint>
  <link name="forearm">
    <inertial><mass value="1.200"/><origin xyz="0 0 -0.1099"/>
      <inertia ixx="0.00719" iyy="0.00719" izz="0.00074" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="wrist_cuff_mount" type="fixed">
    <parent link="forearm"/><child link="wrist_cuff"/><origin xyz="0 0 -0.2555"/>
  </joint>
  <link name="wrist_cuff">
    <!-- exoskeleton wrist cuff and handle: 0.5 kg -->
    <inertial><mass value="0.5"/><origin xyz="0 0 0"/>
      <inertia ixx="0.0006" iyy="0.0006" izz="0.0004" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="hand_mount" type="fixed">
    <parent link="wrist_cuff"/><child link="hand"/><origin xyz="0 0 -0.0956"/>
  </joint>
  <link name="hand">
    <!-- the hand's COM: the point where a Cartesian hand force and a payload act -->
    <inertial><mass value="0.450"/><origin xyz="0 0 0"/>
      <inertia ixx="0.00142" iyy="0.00142" izz="0.00020" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
</robot>
