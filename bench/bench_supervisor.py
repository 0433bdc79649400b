"""Cost of the safety supervisor per control cycle, 5 joints (target: median ≤ 15 µs).

Measured: ``check(cycle, state)`` on a fresh measured state plus ``limit(tau, q_ref)`` on a controller
torque (every state and command monitor, the limiter with i²t), in RUNNING with nothing wrong — the
path every cycle takes. Baselines in the same run: the ``PassThroughSupervisor`` (clip only), and a
bare ``np.clip`` of the torque. The states are recorded from the simulator beforehand, so only the
supervisor is timed.

Run: ``.venv/bin/python bench/bench_supervisor.py``
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import median_us, row

from drivers.sim_backend import SimJointInterface
from drivers.sim_backend.build import make_plant
from exort.assembly.safety_config import build_supervisor, load_safety
from exort.model import load_robot
from hal.types import JointCommand, JointState
from safety.pass_through import PassThroughSupervisor
from safety.state import Event, RunState

PERIOD = 0.001
N_STATES = 4000


def recorded_states() -> tuple[list[JointState], np.ndarray, np.ndarray]:
    """States, torques and references of a slow sinusoidal movement on the simulator (PD + gravity)."""
    robot = load_robot()
    plant = make_plant(robot)
    q0 = np.array([0.4, 0.3, 0.1, 1.0, 0.0])
    joints = SimJointInterface(plant, robot.joint_names, period_s=PERIOD, q0=q0)
    joints.configure()
    joints.activate()
    kp, kd = np.array([200.0, 200, 60, 80, 10]), np.array([20.0, 20, 6, 8, 1])
    states, taus, refs = [], [], []
    for k in range(N_STATES):
        s = joints.read()
        q_ref = q0 + 0.2 * np.sin(2 * np.pi * 0.5 * k * PERIOD)
        tau = robot.gravity(s.q) - kp * (s.q - q_ref) - kd * s.dq
        joints.write(JointCommand(np.clip(tau, -robot.torque_peak, robot.torque_peak)))
        states.append(s)
        taus.append(tau)
        refs.append(q_ref)
    return states, np.array(taus), np.array(refs)


def main() -> None:
    robot = load_robot()
    states, taus, refs = recorded_states()
    sup = build_supervisor(load_safety(), robot, PERIOD)
    sup.fire(Event.ARM)
    for k in range(1000):  # arm on the first recorded (resting) state, with advancing stamps
        rest = states[0].copy()
        rest.stamp_ns = k - 1000
        sup.check(k, rest)
        sup.limit(None)
        if sup.state is RunState.HOLD:
            break
    assert sup.state is RunState.HOLD, f"arming failed: {sup.state}, {sup.machine.causes}"
    sup.fire(Event.START)
    passthrough = PassThroughSupervisor(robot.torque_peak)
    i = [0]

    def supervised() -> None:
        j = i[0] % N_STATES
        i[0] += 1
        sup.check(j, states[j])
        sup.limit(taus[j], refs[j])

    def pass_through() -> None:
        j = i[0] % N_STATES
        i[0] += 1
        passthrough.check(j, states[j])
        passthrough.limit(taus[j], refs[j])

    def bare_clip() -> None:
        j = i[0] % N_STATES
        i[0] += 1
        np.clip(taus[j], -robot.torque_peak, robot.torque_peak)

    # the states follow in order (stamps advance), as in the loop: restart the index for each
    results = []
    for label, fn in (("SafetySupervisor check + limit", supervised), ("PassThroughSupervisor check + limit",
                      pass_through), ("bare np.clip of the torque", bare_clip)):
        i[0] = 0
        results.append((label, median_us(fn, repeats=N_STATES - 400, warmup=200)))
    assert sup.state is RunState.RUNNING, f"the benchmark left RUNNING: {sup.state}, {sup.machine.causes}"

    # the other path: a category-2 hold, where limit(None) runs the stop law (gravity, PD) and the limiter
    sup.fire(Event.PAUSE)

    def holding() -> None:
        j = i[0] % N_STATES
        i[0] += 1
        sup.check(j, states[j])
        sup.limit(None)

    i[0] = 0
    hold_us = median_us(holding, repeats=N_STATES - 400, warmup=400)
    print("supervisor cost per cycle, 5 joints (median of single calls)")
    for label, value in results:
        print(row(label, value, "µs", "target ≤ 15 µs" if label.startswith("Safety") else "baseline"))
    print(row("SafetySupervisor in a stop (stop law + limit)", hold_us, "µs", "replaces the controller"))


if __name__ == "__main__":
    main()
