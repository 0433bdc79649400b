"""Interaction in a session: the joint state's interaction torque (a driver's sensor, else the loop's
observer), the per-exercise ``mode:`` of a session file (refusals on one line naming file, exercise, key
and value), the default virtual arm and weight support's joints as built for a session, and a session
shaped by a mode on the simulator with a simulated patient (lockstep)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from exort.assembly.build import Assembled, assemble
from exort.interaction.mode_config import INERTIA_FLOOR
from exort.interaction.moded_reference import ModedReference
from exort.model import load_robot
from exort.paths import CONFIG_DIR
from exort.trajectory.reference import Reference
from exort.trajectory.session import SessionReference
from hal.errors import ConfigError
from hal.types import JointState

HOME = {"shoulder_flexion": 10, "shoulder_abduction": 10, "shoulder_rotation": 0, "elbow_flexion": 30,
        "forearm_pronation": 0}


def _exercise(mode: Any = None, reps: int = 1) -> dict[str, Any]:
    ex: dict[str, Any] = {"name": "elbow", "kind": "point_to_point", "repetitions": reps, "rest": 0.5,
                          "start": {"elbow_flexion": 20},
                          "targets": [{"posture": {"elbow_flexion": 90}, "hold": 0.5, "duration": 2.0}]}
    if mode is not None:
        ex["mode"] = mode
    return ex


def _files(tmp_path: Path, exercises: list[dict[str, Any]], simulated: dict[str, Any] | None,
           max_torque: float | None = None) -> tuple[Path, Path]:
    session = tmp_path / "s.yaml"
    session.write_text(yaml.safe_dump({"name": "s", "units": "deg", "home": HOME, "exercises": exercises}))
    profile = yaml.safe_load((CONFIG_DIR / "patients" / "default.yaml").read_text())
    if simulated is not None:
        profile["simulated"] = simulated
    if max_torque is not None:
        profile["max_interaction_torque"] = max_torque
    patient = tmp_path / "p.yaml"
    patient.write_text(yaml.safe_dump(profile))
    return session, patient


def _run(run: Assembled, on_cycle: Any = None) -> str:
    try:
        return run.loop.run(max_cycles=200_000, on_cycle=on_cycle, every=1)
    finally:
        run.loop.joints.shutdown()
        run.loop.ring.close()


def _sensed(run: Assembled) -> tuple[np.ndarray, np.ndarray]:
    """Run ``run`` to its end; per cycle, the state's interaction torque and the patient's torque of the period that
    ended at that state (the ground truth)."""
    joints: Any = run.loop.joints
    seen, truth = [], []
    last = np.zeros(5)

    def sample(loop: Any) -> None:
        nonlocal last
        assert loop.state.tau_interaction is not None
        seen.append(loop.state.tau_interaction.copy())
        truth.append(last)
        last = joints.patient_torque.copy()

    assert _run(run, sample) == "completed"
    return np.array(seen), np.array(truth)


def _deploy(tmp_path: Path, **keys: Any) -> str:
    """The simulator's deploy config with ``keys`` set, as a file."""
    deploy = yaml.safe_load((CONFIG_DIR / "deploy" / "sim.yaml").read_text())
    deploy.update(keys)
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(deploy))
    return str(tmp_path / "d.yaml")


def test_the_observer_fills_the_interaction_torque_and_tracks_the_simulated_patient(tmp_path: Path) -> None:
    session, patient = _files(tmp_path, [_exercise()], {"strength": 0.6, "tremor_amplitude": 0.3, "seed": 1})
    estimate, truth = _sensed(assemble(session=str(session), patient=str(patient), fast=True))
    e, t = estimate[1:], truth[1:]
    elbow = 3
    assert np.sqrt(np.mean(t[:, elbow] ** 2)) > 0.5  # the patient did push
    # the issue's observer target, in a closed-loop session: RMS error at most 10 % of the torque's RMS
    err = np.sqrt(np.mean((e[:, elbow] - t[:, elbow]) ** 2))
    assert err <= 0.1 * np.sqrt(np.mean(t[:, elbow] ** 2))


def test_the_simulators_interaction_sensor_reads_the_patients_torque(tmp_path: Path) -> None:
    session, patient = _files(tmp_path, [_exercise()], {"strength": 0.6, "seed": 2})
    deploy = _deploy(tmp_path, interaction_sensor="ideal")
    seen, truth = _sensed(assemble(session=str(session), patient=str(patient), deploy=deploy, fast=True))
    assert np.abs(truth).max() > 0.5
    assert np.array_equal(seen, truth)  # the sensor, not the estimate


def test_the_tared_ft_cuff_sensor_fills_the_interaction_torque_with_the_patients(tmp_path: Path) -> None:
    """Noiseless and unfiltered, with a large constant bias that the tare at enable removes: the joint state's
    interaction torque is the patient's torque (the elbow moves 20° to 90°: J_S has full rank), and the
    observer never runs."""
    session, patient = _files(tmp_path, [_exercise()], {"strength": 0.6, "tremor_amplitude": 0.3, "seed": 5})
    bias = [20.0, -10.0, 40.0, 2.0, -1.0, 0.5]
    deploy = _deploy(tmp_path, interaction_sensor="ft_cuff", ft_sensor={"cutoff_hz": None, "bias": bias})
    run = assemble(session=str(session), patient=str(patient), deploy=deploy, fast=True)
    seen, truth = _sensed(run)
    joints: Any = run.loop.joints
    assert np.array_equal(joints.ft_cuff.processing.bias, bias)
    assert np.abs(truth).max() > 0.5
    assert np.allclose(seen, truth, atol=1e-9)
    assert run.loop.observer is not None and np.array_equal(run.loop.observer.residual, np.zeros(5))


def test_a_drivers_sensed_interaction_torque_is_kept(tmp_path: Path) -> None:
    session, patient = _files(tmp_path, [_exercise()], None)
    run = assemble(session=str(session), patient=str(patient), fast=True)
    sensed = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    state = JointState.zeros(5)
    state.tau_interaction = sensed
    try:
        assert run.loop._interaction(state).tau_interaction is sensed
        unsensed = run.loop._interaction(JointState.zeros(5)).tau_interaction
        assert unsensed is not None and np.isfinite(unsensed).all()
    finally:
        run.loop.joints.shutdown()
        run.loop.ring.close()


@pytest.mark.parametrize(("mode", "key", "value"), [
    ("free", "exercises[0].mode", "'free'"),
    ({"name": "weight_support", "fraction": 150}, "exercises[0].mode.fraction", "150"),
    ({"name": "active_assisted", "forgetting": 0}, "exercises[0].mode.forgetting", "0"),
    ({"name": "resistive", "stiffness": [1, 2, 3, 4, -5]}, "exercises[0].mode.stiffness", "-5"),
    ({"name": "transparent", "inertia": 0}, "exercises[0].mode.inertia", "0"),
    ({"name": "transparent", "stiffnes": 3}, "exercises[0].mode.stiffnes", "unknown key"),
])
def test_a_bad_mode_is_refused_on_one_line_naming_file_exercise_key_and_value(
        tmp_path: Path, mode: Any, key: str, value: str) -> None:
    session, patient = _files(tmp_path, [_exercise(mode)], None)
    with pytest.raises(ConfigError) as err:
        assemble(session=str(session), patient=str(patient), fast=True)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f"{session}: {key}: ") and value in message


def test_passive_is_the_session_reference_unchanged(tmp_path: Path) -> None:
    session, patient = _files(tmp_path, [_exercise(), _exercise("passive")], None)
    run = assemble(session=str(session), patient=str(patient), fast=True)
    try:
        moded = run.loop.reference
        assert isinstance(moded, ModedReference)
        plain = SessionReference(moded.base.session)
        home = plain.session.home
        assert np.array_equal(moded.start(home, np.zeros(5)).q, plain.start(home, np.zeros(5)).q)
        while not plain.done:
            a, b = moded.next(plain.period), plain.next(plain.period)
            for x, y in ((a.q, b.q), (a.dq, b.dq), (a.ddq, b.ddq), (a.dddq, b.dddq)):
                assert np.array_equal(x, y)
            assert np.isnan(moded.mode_torque).all()
        assert moded.done
    finally:
        run.loop.joints.shutdown()
        run.loop.ring.close()


def test_assist_as_needed_completes_every_repetition_of_a_patient_without_effort(tmp_path: Path) -> None:
    reps = 3
    session, patient = _files(tmp_path, [_exercise({"name": "active_assisted", "tunnel": 3}, reps)],
                              {"strength": 0.0})
    run = assemble(session=str(session), patient=str(patient), fast=True)
    peak = np.full(reps, -np.inf)

    def sample(loop: Any) -> None:
        rep = loop.reference.progress[1]
        if rep >= 0:
            peak[rep] = max(peak[rep], loop.state.q[3])

    assert _run(run, sample) == "completed"
    target, tunnel = np.radians([90.0, 3.0])
    # each repetition's elbow reaches the target to within the tunnel
    assert (peak >= target - tunnel).all(), np.degrees(peak)


def test_a_spastic_patient_pauses_the_exercise_and_the_summary_names_the_catch(tmp_path: Path) -> None:
    fast = _exercise()
    fast["targets"][0].pop("duration")  # at the patient's top speed: above the catch velocity
    session, patient = _files(tmp_path, [fast], {"strength": 0.0, "spasticity_gain": 50.0, "catch_velocity": 0.5}, 20.0)
    run = assemble(session=str(session), patient=str(patient), fast=True)
    assert _run(run) == "paused: spasticity_catch"
    events = [e for e in run.supervisor.log.records if e.cause == "spasticity_catch"]
    assert events and events[0].joint == 3 and events[0].after == "PAUSED"


def _modes(tmp_path: Path, exercises: list[dict[str, Any]]) -> list[Any]:
    session, patient = _files(tmp_path, exercises, None)
    run = assemble(session=str(session), patient=str(patient), fast=True)
    try:
        moded = run.loop.reference
        assert isinstance(moded, ModedReference)
        return moded.modes
    finally:
        run.loop.joints.shutdown()
        run.loop.ring.close()


@pytest.mark.parametrize("unattended", [True, False])
def test_a_real_time_pause_ends_the_run_only_when_no_operator_can_resume_it(tmp_path: Path, unattended: bool) -> None:
    """In real time the same catch pauses; with an operator input the run holds PAUSED (here: until the cycle
    budget), with none (``run_unattended``: no socket, no keys) it ends as under lockstep, in the hold after
    the pause. Bounded in cycles (8 s of them, about 3× the unattended run's length), not in wall time."""
    fast = _exercise()
    fast["targets"][0].pop("duration")
    session, patient = _files(tmp_path, [fast], {"strength": 0.0, "spasticity_gain": 50.0, "catch_velocity": 0.5}, 20.0)
    run = assemble(session=str(session), patient=str(patient), fast=False, hold_s=0.2)
    assert not run.loop.scheduler.lockstep
    if unattended:
        run.loop.run_unattended()
    budget = round(8.0 * run.rate_hz)
    try:
        outcome = run.loop.run(max_cycles=budget)
    finally:
        run.loop.joints.shutdown()
        run.loop.ring.close()
    pause = next(e.cycle for e in run.supervisor.log.records if e.cause == "spasticity_catch")
    if unattended:
        assert outcome == "paused: spasticity_catch" and run.loop.cycle < budget
    else:
        assert outcome == "max_cycles" and run.supervisor.state.value == "PAUSED" and pause < budget


def test_the_default_virtual_arm_is_no_heavier_than_each_joints_own_dynamics(tmp_path: Path) -> None:
    (default,), robot = _modes(tmp_path, [_exercise("transparent")]), load_robot()
    own = np.diag(robot.mass_matrix(np.radians([10.0, 10.0, 0.0, 20.0, 0.0])))  # at the exercise's start
    assert np.all(default.arm.inertia <= np.maximum(own, INERTIA_FLOOR))
    assert np.all(default.arm.inertia >= INERTIA_FLOOR)
    assert np.all(default.arm.damping <= robot.viscous_friction)
    (given,) = _modes(tmp_path, [_exercise({"name": "transparent", "inertia": 0.3, "damping": 2.0})])
    assert np.array_equal(given.arm.inertia, np.full(5, 0.3)) and np.array_equal(given.arm.damping, np.full(5, 2.0))


def test_weight_support_leaves_a_share_of_the_weight_on_the_moved_joints_only(tmp_path: Path) -> None:
    (mode,) = _modes(tmp_path, [_exercise({"name": "weight_support", "fraction": 40})])
    q = np.radians([30.0, 20.0, 10.0, 60.0, 5.0])
    torque = mode.sample(q, np.zeros(5), Reference.hold(q), np.zeros(5))[4]  # inside the walls: τ_env alone
    g = load_robot().gravity(q)
    assert np.allclose(torque[3], -0.6 * g[3])  # the elbow, which the exercise moves: the patient carries 60 %
    assert np.array_equal(np.delete(torque, 3), np.zeros(4))  # the others: the robot carries all of it


def test_assist_as_needed_adapts_after_every_repetition_the_last_of_each_exercise_too(tmp_path: Path) -> None:
    """Each active_assisted exercise's gain curve has one entry per repetition plus the gain after its last: the
    first exercise's last repetition ends when the next exercise begins, the session's last when it is done."""
    reps = 2
    assist = {"name": "active_assisted", "gain": 20.0, "forgetting": 0.5, "learning": 0.0}
    session, patient = _files(tmp_path, [_exercise(assist, reps), _exercise(assist, reps)], None)
    run = assemble(session=str(session), patient=str(patient), fast=True)
    try:
        moded = run.loop.reference
        assert isinstance(moded, ModedReference)
        moded.start(moded.base.session.home, np.zeros(5))
        while not moded.done:
            moded.next(moded.base.period)
        for _ in range(3):  # cycles after the end adapt nothing more
            moded.next(moded.base.period)
    finally:
        run.loop.joints.shutdown()
        run.loop.ring.close()
    for mode in moded.modes:  # without learning, each repetition's end halves the gain
        assert [float(g[3]) for g in mode.gains] == [20.0 * 0.5**r for r in range(reps + 1)]
