"""Shared by the interaction benches: sessions and patients written as files, run as ``exort run --fast`` runs.

``run_session`` assembles a session exactly as ``exort run --fast`` does (the sim backend with the
profile's simulated patient, the ADTSMC, the safety supervisor, the momentum observer) and runs it in
lockstep, sampling every cycle: the true patient torque (the plant's ground truth), the estimate, the
mode's torque, q, q̇, the progress indices. ``gravity_only=True`` rebuilds the loop around the same joints,
reference and observer with a plain gravity-compensation controller and a pass-through supervisor
(the baseline of the transparency target). Bench code, not the runtime.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from exort.assembly.build import assemble
from exort.controllers.base import Controller
from exort.loop.control_loop import ControlLoop
from exort.loop.scheduler import Scheduler
from exort.model import RobotModel
from exort.paths import CONFIG_DIR
from exort.trajectory.reference import Reference
from hal.types import FloatArray, JointState
from safety.pass_through import PassThroughSupervisor

JOINTS = ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation", "elbow_flexion", "forearm_pronation")
HOME = {"shoulder_flexion": 10, "shoulder_abduction": 10, "shoulder_rotation": 0, "elbow_flexion": 30,
        "forearm_pronation": 0}


class GravityCompensation(Controller):
    """τ = ĝ(q): the arm's weight carried, nothing else (the transparency baseline)."""

    name = "gravity_compensation"

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot

    def reset(self, state: JointState, ref: Reference) -> None:
        return None

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        return np.asarray(self.robot.gravity(state.q))

    def diagnostics(self) -> dict[str, FloatArray]:
        return {}


@dataclass
class Trace:
    """Per cycle of one run: columns (cycles, n) or (cycles,)."""

    outcome: str
    true_tau: FloatArray
    est_tau: FloatArray
    mode_tau: FloatArray
    q: FloatArray
    dq: FloatArray
    q_d: FloatArray
    exercise: FloatArray
    repetition: FloatArray
    gains: list[FloatArray]
    step_ns: FloatArray
    phase_ns: FloatArray


def write_files(folder: Path, exercises: list[dict[str, Any]], simulated: dict[str, Any],
                max_torque: float | None = None, monitors: bool = True) -> tuple[Path, Path]:
    """The session and patient files (the shipped default profile plus ``simulated``; without its
    interaction-torque bound, so without the interaction monitors, when not ``monitors``)."""
    session = folder / "session.yaml"
    session.write_text(yaml.safe_dump({"name": "bench", "units": "deg", "home": HOME, "exercises": exercises}))
    profile = yaml.safe_load((CONFIG_DIR / "patients" / "default.yaml").read_text())
    profile["simulated"] = simulated
    if max_torque is not None:
        profile["max_interaction_torque"] = max_torque
    if not monitors:
        profile.pop("max_interaction_torque", None)
    patient = folder / "patient.yaml"
    patient.write_text(yaml.safe_dump(profile))
    return session, patient


def run_session(exercises: list[dict[str, Any]], simulated: dict[str, Any], *, gravity_only: bool = False,
                observer: bool = True, max_torque: float | None = None) -> Trace:
    """One lockstep run (see the module docstring); ``observer=False`` runs the loop without the interaction
    observer and its monitors (the loop before issue 19, for the cost baseline)."""
    with tempfile.TemporaryDirectory() as tmp:
        session, patient = write_files(Path(tmp), exercises, simulated, max_torque, monitors=observer)
        run = assemble(session=str(session), patient=str(patient), fast=True)
    loop = run.loop
    if gravity_only or not observer:
        built = loop
        controller = GravityCompensation(built.robot) if gravity_only else built.controller
        supervisor = PassThroughSupervisor(built.robot.torque_peak) if gravity_only else built.supervisor
        loop = ControlLoop(built.joints, controller, built.reference, supervisor, built.robot,
                           Scheduler(built.scheduler.config), observer=built.observer if observer else None)
        built.ring.close()
    joints: Any = loop.joints
    rows: dict[str, list[Any]] = {k: [] for k in ("true", "est", "mode", "q", "dq", "q_d", "ex", "rep", "ns", "ph")}
    last = np.zeros(joints.n)

    def sample(lp: ControlLoop) -> None:
        nonlocal last
        s = lp.state
        for key, value in (("true", last), ("est", s.tau_interaction), ("mode", lp.reference.mode_torque), ("q", s.q),
                           ("dq", s.dq), ("q_d", lp.ref.q), ("ex", lp.reference.progress[0]),
                           ("rep", lp.reference.progress[1]), ("ns", lp._phase_ns.sum()), ("ph", lp._phase_ns)):
            rows[key].append(np.array(value, dtype=float))
        last = joints.patient_torque.copy()

    try:
        outcome = loop.run(max_cycles=2_000_000, on_cycle=sample, every=1)
    finally:
        loop.joints.shutdown()
        loop.ring.close()
    mode = loop.reference.modes[0] if hasattr(loop.reference, "modes") else None
    gains = list(getattr(mode, "gains", []))
    a = {k: np.array(v) for k, v in rows.items()}
    return Trace(outcome, a["true"], a["est"], a["mode"], a["q"], a["dq"], a["q_d"], a["ex"], a["rep"], gains, a["ns"],
                 a["ph"])
