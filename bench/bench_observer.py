"""Accuracy and cost of the interaction-torque observer (``exort.interaction.momentum_observer``).

A simulated patient (strength 0.6, 6 Hz tremor of 0.3 N·m at the shoulder, 0.1 N·m at the forearm)
reaches between two poses every 2 s for 20 s, while the robot holds a weak PD + gravity compensation
around the patient's own goals (lockstep, 1 kHz control, 5 kHz plant). The observer runs on the nominal
model; the plant is nominal, then ±20 % in every link mass. Printed per plant and bandwidth: the RMS of
the estimate's error as a share of the true torque's RMS (all joints pooled), and the median cost of one
``update`` beside ``pinocchio.aba`` in the same run. The issue's target: ≤ 10 % at ≥ 10 Hz, nominal plant.

Run: ``.venv/bin/python bench/bench_observer.py``
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import median_us, pinocchio_baseline, row

from drivers.sim_backend.build import make_plant
from drivers.sim_backend.driver import SimJointInterface
from drivers.sim_backend.ft_sensor import SimFtCuff
from drivers.sim_backend.patient import PatientModel, SimulatedPatient
from exort.interaction.momentum_observer import MomentumObserver
from exort.model import RobotModel, load_robot
from hal.config_section import Section
from hal.types import JointCommand

PERIOD = 1e-3
POSES = (np.array([0.2, 0.3, -0.2, 0.6, -0.3]), np.array([0.8, 0.7, 0.3, 1.4, 0.4]))


def patient(n: int) -> SimulatedPatient:
    base = PatientModel.from_section(Section({}, "bench"), n)
    model = dataclasses.replace(base, strength=np.full(n, 0.6), tremor_amplitude=np.array([0.3, 0.3, 0.2, 0.2, 0.1]),
                                reaction_delay_s=0.15, movement_time_s=1.2, seed=1)
    return SimulatedPatient(model, n)


def error_share(nominal: RobotModel, plant_robot: RobotModel, bandwidth_hz: float, seconds: float = 20.0,
                ft_cuff: SimFtCuff | None = None) -> float:
    """RMS(estimate − truth) / RMS(truth), pooled over joints, after the first second: the observer's estimate
    at ``bandwidth_hz``, or with ``ft_cuff`` the F/T cuff sensor's torque in the joint state."""
    sim_patient = patient(nominal.n)
    sim = SimJointInterface(make_plant(plant_robot), nominal.joint_names, period_s=PERIOD, q0=POSES[0],
                            patient=sim_patient, ft_cuff=ft_cuff)
    sim.configure()
    sim.activate()
    observer = MomentumObserver(nominal, bandwidth_hz)
    state = sim.read()
    observer.reset(state.q, state.dq)
    kp, kd = np.array([20.0, 20.0, 10.0, 10.0, 2.0]), np.array([2.0, 2.0, 1.0, 1.0, 0.2])
    errors, truths = [], []
    goal = POSES[0]
    for k in range(round(seconds / PERIOD)):
        if k % 2000 == 0:
            goal = POSES[(k // 2000 + 1) % 2]
            sim_patient.cue(k * PERIOD, goal, k // 4000)
        sim.write(JointCommand(nominal.gravity(state.q) + kp * (goal - state.q) - kd * state.dq))
        state = sim.read()
        estimate = observer.update(state.q, state.dq, state.tau, PERIOD)
        if state.tau_interaction is not None:  # the F/T cuff sensor's, in place of the estimate
            estimate = state.tau_interaction
        if k * PERIOD >= 1.0:
            errors.append(estimate - sim.patient_torque)
            truths.append(sim.patient_torque.copy())
    return float(np.sqrt(np.mean(np.square(errors))) / np.sqrt(np.mean(np.square(truths))))


def observer_cost(robot: RobotModel, aba: float) -> None:
    """Print the median cost of one ``MomentumObserver.update`` beside ``aba`` [µs], timed in the same run."""
    observer = MomentumObserver(robot, 20.0)
    q, dq, tau = POSES[1], np.full(robot.n, 0.3), np.ones(robot.n)
    observer.reset(q, dq)
    cost = median_us(lambda: observer.update(q, dq, tau, PERIOD))
    print(row("MomentumObserver.update", cost, "µs", f"{cost / aba:.1f} × aba"))


def main() -> None:
    robot = load_robot()
    observer_cost(robot, pinocchio_baseline(robot.model)[0])
    print("estimate error, RMS share of the true interaction torque (t ≥ 1 s)")
    for label, plant_robot in (("nominal plant", robot), ("masses +20 %", robot.perturbed(mass_scale=1.2)),
                               ("masses −20 %", robot.perturbed(mass_scale=0.8))):
        for bandwidth in (10.0, 20.0, 40.0):
            share = error_share(robot, plant_robot, bandwidth)
            print(row(f"{label}, {bandwidth:g} Hz", 100.0 * share, "%"))


if __name__ == "__main__":
    main()
