# Deployment of the simulated exoskeleton (exort run --backend sim): loop pacing and the plant.
scheduler:
  rate_hz: 1000          # control rate [Hz]
  # paced: real time, and the simulated arm pauses while the loop is stalled (a shared or non-real-time
  #   host); realtime: the plant follows the wall clock through stalls (the physics of a late loop);
  #   lockstep: simulated time as fast as the CPU allows (exort run --fast). See exort/loop/scheduler.py.
  policy: paced
  busy_wait_us: 100      # spin this long before each deadline instead of sleeping (timer slack)
  fifo_priority: 80      # SCHED_FIFO for the loop's thread where the OS grants it (rtprio / CAP_SYS_NICE);
                         #   refused: one warning saying what to grant, and the normal policy. null: never ask
  lock_memory: false     # mlockall (needs a memlock limit / CAP_IPC_LOCK)
  cpus: null             # e.g. [1] to pin the loop to CPU 1
plant:
  rate_hz: 5000          # integration rate [Hz], from the control rate to 100000
  noise_q: 0.0           # measurement noise, standard deviation [rad], at most 1
  noise_dq: 0.0          # [rad/s], at most 10
  encoder_resolution: null   # joint-side position quantum [rad]; at most 1.5e-4 at 1 kHz (docs/safety.md)
  seed: 0
# What fills the joint state's interaction torque (docs/interaction.md): none, the loop's momentum observer
# estimates it; ideal, the simulated patient's true torque; ft_cuff, a six-axis F/T sensor at a cuff, tau = J^T W
# (then the ft_sensor section below, every key optional; refused with any other choice).
interaction_sensor: none
# ft_sensor:
#   frame: wrist_cuff     # the robot model's frame the sensor is mounted on
#   xyz: [0.0, 0.0, 0.0]  # the sensor frame's offset from it [m]
#   rpy: [0.0, 0.0, 0.0]  # and its roll, pitch, yaw [rad]
#   cutoff_hz: 20         # first-order low-pass [Hz], below half the control rate; null: unfiltered
#   tare_samples: 100     # readings averaged into the bias at enable
#   noise_force: 0.0      # reading noise, standard deviation [N], at most 100
#   noise_moment: 0.0     # [N·m], at most 10
#   bias: [0, 0, 0, 0, 0, 0]  # constant offset [N, N, N, N·m, N·m, N·m]
#   seed: 0
