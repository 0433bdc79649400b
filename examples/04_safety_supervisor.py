"""04: the safety supervisor between a controller and the joints: a range-of-motion trip and its stop.

A PD + gravity controller is asked to take the elbow to 150°, beyond the patient's range of motion. The
supervisor checks every measured state and every command; when the elbow leaves its range (plus the soft
margin) it latches FAULT and reacts with its category-2 stop law (Ruckig deceleration, then a
gravity-compensated hold: the arm never drops), and its limiter clamps every written torque to the peak
and torque-rate limits. Leaving FAULT takes a reset once the elbow is back in range. Prints the event log
and the hold.
Run: ``.venv/bin/python examples/04_safety_supervisor.py``
"""

import numpy as np

from drivers.sim_backend import SimJointInterface
from drivers.sim_backend.build import make_plant
from exort.assembly.safety_config import build_supervisor, load_safety
from exort.model import load_robot
from exort.paths import resolve
from exort.trajectory.patient import load_patient
from safety.state import Event, RunState
from safety.verdict import Action

PERIOD = 1e-3
robot = load_robot()
patient = load_patient(resolve("default", "patients"), robot)
sup = build_supervisor(load_safety(), robot, PERIOD, rom=patient.range_of_motion,
                       patient_velocity=patient.limits.velocity)
q0 = patient.rest.copy()
target = q0.copy()
target[3] = np.radians(150.0)  # elbow flexion beyond the patient's range
kp, kd = np.array([300.0, 300, 150, 150, 30]), np.array([25.0, 25, 12, 12, 2])

with SimJointInterface(make_plant(robot), robot.joint_names, period_s=PERIOD, q0=q0) as joints:
    joints.configure()
    joints.activate()
    sup.fire(Event.ARM)
    written, started = [], -1
    for cycle in range(4000):
        state = joints.read()
        verdict = sup.check(cycle, state)
        if started < 0 and sup.state is RunState.HOLD:  # armed (start-up checks passed): start
            sup.fire(Event.START)
            started = cycle
        if verdict.action is Action.CONTROL:
            ramp = np.clip((cycle - started) * PERIOD / 2.0, 0.0, 1.0)  # 2 s from the rest posture to the target
            q_d = q0 + ramp * (target - q0)
            command = sup.limit(robot.gravity(state.q) - kp * (state.q - q_d) - kd * state.dq, q_d)
        else:  # arming, stopping or holding: the supervisor's own law
            command = sup.limit(None)
        joints.write(command)
        written.append(command.values.copy())
    state = joints.read()

for record in sup.log.records:
    print(f"cycle {record.cycle:5d}  {record.message(robot.joint_names)}")
w = np.array(written)
print(f"final state {sup.state.name}; elbow held at {np.degrees(state.q[3]):.1f}° "
      f"(range {np.degrees(patient.range_of_motion[3, 1]):.0f}° max), |q̇| max {np.abs(state.dq).max():.4f} rad/s")
print("peak written torque per joint [N·m]:", np.round(np.abs(w).max(axis=0), 2))
assert sup.state is RunState.FAULT and sup.category == 2 and np.abs(state.dq).max() < 1e-3
assert (np.abs(w) <= robot.torque_peak + 1e-9).all()
