# Safety supervisor: monitor thresholds, reactions per cause, stop laws. Units: rad, rad/s, N·m, s.
# Per-joint limits come from the robot (configs/robot/exo5.yaml: mechanical limits, velocity, peak and
# continuous torque, torque rate) and the patient profile (range of motion, velocity); this file adds
# the margins and how to react. Loaded by exort/assembly/safety_config.py; unknown keys are refused, and so is
# a value outside its range [in brackets] (docs/safety.md, "Threshold ranges"): one that would disable its monitor.
limits:
  rom_margin: 0.05            # [0, 0.2] rad beyond the patient's range before position_rom trips (overshoot, noise)
  patient_velocity_factor: 1.5  # [1, 3]: over-speed at min(robot velocity limit, factor x patient max velocity)
  thermal_time_at_peak: 2.0   # [0.1, 30] s at peak torque from cold before the i²t fold-back to continuous torque
monitors:
  rom_outward_velocity: 0.02  # [0, 0.2] rad/s: outside the range and moving further out faster than this trips
  tracking_error: 0.2         # [0.01, half the narrowest joint's mechanical range] rad (11°): |q − q_d| bound in control
  saturation_time: 0.2        # [0, thermal_time_at_peak] s of |τ| ≥ peak in a row
  torque_rate_jump_factor: 2.0  # [1, 10]: a requested |Δτ| per cycle above 2 × the rate limit is a jump
  stale_cycles: 3             # [1, 100] repeated / frozen samples in a row
  frozen_velocity: 0.05       # [0, 0.5] rad/s: an unchanged q while |q̇| is above this is a frozen sensor
  overrun_streak: 10          # [1, 100] late cycles in a row
  stall_periods: 100          # [2, 1 s of periods]: a late cycle this many periods after the last (0.1 s at 1 kHz) is a stall
interaction:                  # the person's torque on the joints (docs/modes.md); its bound per joint is the patient's
  observer_bandwidth_hz: 20.0 # [1, 100] Hz: the sensorless estimate's corner, where no sensor measures it
  window: 0.05                # [0.001, 1] s above max_interaction_torque in a row before interaction_torque trips
  catch_velocity: 0.3         # [0, 5] rad/s: a spasticity catch needs the joint moving faster than this
  catch_torque: 3.0           # [0.1, 50] N·m opposing the motion, and
  catch_rate: 60.0            # [1, 10000] N·m/s rising at least this fast over one cycle
arming_cycles: 20             # healthy cycles with the brakes released before HOLD
stop:
  stop_time: 0.3              # s: category 1/2 decelerations reach zero velocity within this
  plan_fraction: 0.8          # the Ruckig profile ends by 0.8 × stop_time; the rest lets the hold settle
  max_acceleration: 10.0      # rad/s² (per joint list or one value; scaled up if the stop time needs it)
  max_jerk: 200.0             # rad/s³
  hold_bandwidth_hz: 8.0      # hold PD bandwidth
  damping_ratio: 1.0
  yield_fraction: 0.25        # the hold's position term resists a push with at most 0.25 x peak torque (plus gravity and damping), then follows
# stop2: decelerate, hold with gravity compensation (the arm never drops)
# stop1: decelerate, then torque off with brakes;  stop0: torque off with brakes at once
# warn: log and carry on (only for causes the limiter already contains). Unsafe choices are refused.
# yield: pause the session (interaction causes only)
reactions:
  position_rom: stop2
  position_limit: stop1
  overspeed: stop1
  torque_saturation: stop2
  torque_rate: stop2
  nonfinite_state: stop0      # only stop0: a deceleration needs a trustworthy state
  nonfinite_command: stop2
  tracking_error: stop2
  stale_state: stop0          # only stop0
  overrun_streak: stop1
  stall: stop1                # a stop category (stop0, stop1 or stop2)
  background_exception: stop2
  controller_exception: stop2
  drive_fault: stop0          # only stop0 (drive fault, lost communication)
  not_following: stop0        # only stop0 (an enabled drive that does not follow the command)
  thermal: stop2
  estop: stop0                # stop0 or stop1
  stop: stop2                 # operator stop, Ctrl-C / SIGTERM, end of session: stop2 or stop1
  interaction_torque: yield   # yield (pause: decelerate, hold compliantly, the operator resumes) or stop2
  spasticity_catch: yield     # yield or stop2
