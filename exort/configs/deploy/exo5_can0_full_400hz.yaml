# exo5 on the exoskeleton's can0 with the full process image: two TPDOs per drive (statusword + position,
# velocity + torque), so the joint velocity is the drive's own 0x606C. 1680 bits per cycle with worst-case
# stuffing: 69 % of 1 Mbit/s at 400 Hz with the heartbeats (500 Hz would be 86 %, refused).
name: exo5_can0_full_400hz
description: five CST drives on can0 at 400 Hz with the drives' velocity mapped
bus:
  interface: socketcan
  channel: can0
  bitrate: 1000000
  max_load: 0.70
rate_hz: 400
scheduler:                       # read by `exort run`: pacing of the control loop at the SYNC rate
  rate_hz: 400
  policy: realtime
  busy_wait_us: 100
  fifo_priority: 80              # SCHED_FIFO for the loop's thread (docs/deploy.md grants rtprio 95)
  lock_memory: true              # mlockall: no page fault in the cycle (LimitMEMLOCK=infinity)
  # cpus: [3]                    # the loop's thread on the isolated CPU (isolcpus=3), once the PC has one
brake_command: quick_stop        # JointCommand(brake=True): quick stop (0x605A), brakes when stopped
master:
  node_id: 127                   # the master's heartbeat goes out as 0x77F
  heartbeat_ms: 20
  drive_consumer_ms: 100         # each drive's 0x1016: lose the master for 100 ms -> 0x6007 reaction
timeouts:
  boot: 2.0
  sdo: 0.3
  nmt_start: 1.0
  enable_step: 0.25
  tpdo_deadline: 0.6             # of the 2.5 ms period
drive_defaults:
  mode: CST
  eds: exort_cia402_drive.eds
  counts_per_rev: 16384          # 4096-line encoder, quadrature
  heartbeat_ms: 20
  heartbeat_timeout_ms: 60
  quick_stop_option: 2           # slow down on the quick stop ramp, then SWITCH ON DISABLED (brake)
  abort_connection_option: 3     # quick stop when the master is lost
  quick_stop_deceleration: 20.0  # rad/s² at the joint
  rpdo_transmission: event       # targets take effect on receipt (255), not at the next SYNC: the one-cycle
                                 # actuation delay of synchronous RPDOs destabilises the ADTSMC (docs/deploy.md)
  pdo:
    rpdo: [[controlword, target]]
    tpdo: [[statusword, position], [velocity, torque]]
drives:
  # rated torque = motor continuous torque [N·m] (joint continuous / gear); max torque = joint peak in ‰
  - {joint: shoulder_flexion,   node_id: 1, gear_ratio: 100, rated_torque: 0.25, torque_constant: 0.05, max_torque_permille: 2400}
  - {joint: shoulder_abduction, node_id: 2, gear_ratio: 100, rated_torque: 0.25, torque_constant: 0.05, max_torque_permille: 2400}
  - {joint: shoulder_rotation,  node_id: 3, gear_ratio: 100, rated_torque: 0.12, torque_constant: 0.05, max_torque_permille: 2500}
  - {joint: elbow_flexion,      node_id: 4, gear_ratio: 100, rated_torque: 0.15, torque_constant: 0.05, max_torque_permille: 2666}
  - {joint: forearm_pronation,  node_id: 5, gear_ratio: 50,  rated_torque: 0.08, torque_constant: 0.03, max_torque_permille: 2500, direction: -1}
