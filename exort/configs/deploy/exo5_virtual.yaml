# exo5 on python-can's in-process `virtual` bus: the 500 Hz SocketCAN config for hardware-free tests and
# benchmarks, and `exort run --backend can_motor --emulate` (the drive emulator runs in the same process).
name: exo5_virtual
description: five CST drives on python-can's in-process virtual bus at 500 Hz (tests, benchmarks)
bus:
  interface: virtual
  channel: exort
  bitrate: 1000000
  max_load: 0.70
rate_hz: 500
scheduler:                       # read by `exort run`: pacing of the control loop at the SYNC rate
  rate_hz: 500
  policy: realtime
  busy_wait_us: 100
  fifo_priority: 80              # SCHED_FIFO where the OS grants it: under `exort run --emulate` the emulated
                                 # drives answer in the loop's own thread (docs/deploy.md)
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
  tpdo_deadline: 0.6             # of the 2 ms period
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
    tpdo: [[statusword, position, torque]]
drives:
  # rated torque = motor continuous torque [N·m] (joint continuous / gear); max torque = joint peak in ‰
  - {joint: shoulder_flexion,   node_id: 1, gear_ratio: 100, rated_torque: 0.25, torque_constant: 0.05, max_torque_permille: 2400}
  - {joint: shoulder_abduction, node_id: 2, gear_ratio: 100, rated_torque: 0.25, torque_constant: 0.05, max_torque_permille: 2400}
  - {joint: shoulder_rotation,  node_id: 3, gear_ratio: 100, rated_torque: 0.12, torque_constant: 0.05, max_torque_permille: 2500}
  - {joint: elbow_flexion,      node_id: 4, gear_ratio: 100, rated_torque: 0.15, torque_constant: 0.05, max_torque_permille: 2666}
  - {joint: forearm_pronation,  node_id: 5, gear_ratio: 50,  rated_torque: 0.08, torque_constant: 0.03, max_torque_permille: 2500, direction: -1}
