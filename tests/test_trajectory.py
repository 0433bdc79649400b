"""Session references: continuous up to the jerk, within the patient's limits and range of motion, across
every segment join (property-based, on random sessions), and the online run matches the offline plan."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exort.model import RobotModel, load_robot
from exort.trajectory.patient import PatientProfile, load_patient
from exort.trajectory.session import Session, SessionReference, load_session
from exort.trajectory.smoothing import Limits, OnlineSmoother, plan_move

DT = 1e-3
ROBOT = load_robot()
JOINTS = ROBOT.joint_names
# a brisk patient (rad units) so random sessions stay short
ROM = {"shoulder_flexion": (-0.3, 1.8), "shoulder_abduction": (0.0, 1.4), "shoulder_rotation": (-0.7, 0.7),
       "elbow_flexion": (0.2, 2.2), "forearm_pronation": (-1.0, 1.0)}


def fast_patient(tmp: Path, robot: RobotModel = ROBOT) -> PatientProfile:
    data = {
        "name": "brisk", "units": "rad", "speed_scale": 0.9,
        "rest": {j: float(np.mean(ROM[j])) for j in JOINTS},
        "joints": {j: {"range": list(ROM[j]), "max_velocity": 2.0, "max_acceleration": 12.0, "max_jerk": 150.0}
                   for j in JOINTS},
    }
    path = tmp / "brisk.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_patient(path, robot)


def posture(draw: st.DrawFn, margin: float = 0.45) -> dict[str, float]:
    """A random partial posture well inside the range of motion."""
    names = draw(st.lists(st.sampled_from(JOINTS), min_size=1, max_size=5, unique=True))
    out = {}
    for j in names:
        lo, hi = ROM[j]
        out[j] = draw(st.floats(lo + margin * (hi - lo) * 0.5, hi - margin * (hi - lo) * 0.5))
    return out


@st.composite
def exercises(draw: st.DrawFn) -> dict[str, object]:
    kind = draw(st.sampled_from(["point_to_point", "cyclic", "waypoints"]))
    ex: dict[str, object] = {
        "name": f"random {kind}", "kind": kind, "repetitions": draw(st.integers(1, 2)),
        "rest": draw(st.sampled_from([0.0, 0.05])), "speed": draw(st.sampled_from([0.5, 0.8, 1.0])),
    }
    if kind == "point_to_point":
        ex["targets"] = [{"posture": posture(draw), "hold": draw(st.sampled_from([0.0, 0.1]))}
                         for _ in range(draw(st.integers(1, 3)))]
    elif kind == "cyclic":
        j = draw(st.sampled_from(JOINTS))
        ex["center"] = {j: float(np.mean(ROM[j]))}
        ex["amplitude"] = {j: draw(st.floats(0.05, 0.3))}
        ex["period"] = 3.0
    else:
        ex["blend"] = draw(st.sampled_from([0.0, 0.1, 0.25]))
        ex["waypoints"] = [{"posture": posture(draw), "hold": draw(st.sampled_from([0.0, 0.0, 0.1]))}
                           for _ in range(draw(st.integers(2, 4)))]
    return ex


def run_reference(session: Session, q0: np.ndarray, dq0: np.ndarray) -> tuple[np.ndarray, ...]:
    ref = SessionReference(session)
    r = ref.start(q0, dq0)
    q, dq, ddq, dddq = [r.q], [r.dq], [r.ddq], [r.dddq]
    limit = round((session.duration + 30.0) / DT)
    while not ref.done:
        r = ref.next(DT)
        q.append(r.q)
        dq.append(r.dq)
        ddq.append(r.ddq)
        dddq.append(r.dddq)
        assert len(q) < limit, "the session did not finish"
    assert ref.repetitions_done == session.repetitions
    return np.array(q), np.array(dq), np.array(ddq), np.array(dddq)


def check_smooth(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, dddq: np.ndarray, lim: Limits) -> None:
    """Bounded derivatives, and continuity of q, q̇, q̈ at the resolution of one period."""
    tol = 1e-6
    assert np.all(np.abs(dq) <= lim.velocity * (1 + tol) + tol)
    assert np.all(np.abs(ddq) <= lim.acceleration * (1 + tol) + tol)
    assert np.all(np.abs(dddq) <= lim.jerk * (1 + tol) + tol)
    assert np.all(np.abs(np.diff(q, axis=0)) <= lim.velocity * DT + tol)
    assert np.all(np.abs(np.diff(dq, axis=0)) <= lim.acceleration * DT + tol)
    assert np.all(np.abs(np.diff(ddq, axis=0)) <= lim.jerk * DT + tol)
    # q̇ is the derivative of q: the trapezoid rule holds to O(j dt³) + rounding
    assert np.allclose(np.diff(q, axis=0), 0.5 * (dq[1:] + dq[:-1]) * DT, atol=lim.jerk.max() * DT**3 + 1e-9)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(exs=st.lists(exercises(), min_size=1, max_size=3), start=st.floats(0.0, 1.0))
def test_random_sessions_are_smooth_and_stay_within_the_patient_envelope(
    tmp_path: Path, exs: list[dict[str, object]], start: float
) -> None:
    patient = fast_patient(tmp_path)
    path = tmp_path / "random.yaml"
    path.write_text(yaml.safe_dump({"name": "random", "units": "rad", "exercises": exs}))
    session = load_session(path, patient, rate_hz=1 / DT)
    lo, hi = patient.range_of_motion[:, 0], patient.range_of_motion[:, 1]
    q0 = lo + start * (hi - lo)  # the arm starts anywhere in the range, at rest
    q, dq, ddq, dddq = run_reference(session, q0, np.zeros(len(q0)))
    check_smooth(q, dq, ddq, dddq, patient.limits)
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    np.testing.assert_allclose(q[-1], session.steps[-1].target, atol=1e-9)
    assert np.all(dq[-1] == 0.0)


def test_shipped_sessions_run_as_planned(tmp_path: Path) -> None:
    patient = load_patient("default", ROBOT)
    for name in ("shoulder_flexion", "elbow_forearm", "reach_to_mouth"):
        session = load_session(name, patient)
        q, dq, ddq, dddq = run_reference(session, session.home, np.zeros(ROBOT.n))
        check_smooth(q, dq, ddq, dddq, patient.limits)
        assert patient.outside(q.min(0)) < 0 and patient.outside(q.max(0)) < 0
        # starting at home, the online run takes the offline plan's cycles (± 1 per step for rounding)
        assert abs((len(q) - 1) - sum(session.step_cycles)) <= len(session.steps)


def test_a_change_of_target_mid_move_is_smooth() -> None:
    lim = Limits(np.full(2, 1.0), np.full(2, 4.0), np.full(2, 40.0))
    sm = OnlineSmoother(2, DT)
    sm.reset(np.zeros(2), np.zeros(2))
    sm.set_target(np.array([1.0, -0.5]), lim)
    rows = [sm.step() for _ in range(300)]
    assert not sm.finished
    sm.set_target(np.array([-0.2, 0.4]), lim)  # reverse while moving fast
    while not sm.finished:
        rows.append(sm.step())
    q, dq, ddq, dddq = (np.array([getattr(r, a) for r in rows]) for a in ("q", "dq", "ddq", "dddq"))
    check_smooth(q, dq, ddq, dddq, lim)
    np.testing.assert_allclose(q[-1], [-0.2, 0.4], atol=1e-12)


def test_offline_plan_and_online_run_agree() -> None:
    lim = Limits(np.array([0.8, 1.2]), np.array([2.0, 3.0]), np.array([10.0, 30.0]))
    start, target = np.array([0.1, 0.5]), np.array([1.0, -0.3])
    mv = plan_move(start, np.zeros(2), np.zeros(2), target, lim, period=DT, min_duration=1.7)
    assert mv.duration == pytest.approx(round(mv.duration / DT) * DT)  # whole periods
    assert mv.duration >= 1.7
    sm = OnlineSmoother(2, DT)
    sm.reset(start, np.zeros(2))
    sm.set_target(target, lim, 1.7)
    n = 0
    qs = []
    while not sm.finished:
        qs.append(sm.step().q)
        n += 1
    assert n == round(mv.duration / DT) + 1  # the last step reports the finish at rest
    qs_arr = np.array(qs)
    np.testing.assert_allclose(qs_arr.min(0), mv.q_min, atol=1e-9)
    np.testing.assert_allclose(qs_arr.max(0), mv.q_max, atol=1e-9)
    pos, _, _ = mv.trajectory.at_time(0.5)
    np.testing.assert_allclose(qs_arr[499], pos, atol=1e-9)


def test_a_ruckig_failure_in_the_loop_holds_instead_of_raising() -> None:
    lim = Limits(np.full(2, 1.0), np.full(2, 4.0), np.full(2, 40.0))
    sm = OnlineSmoother(2, DT)
    sm.reset(np.array([0.1, 0.2]), np.zeros(2))
    sm.set_target(np.array([0.5, 0.5]), lim)
    for _ in range(100):
        sm.step()
    q_then = sm.ref.q.copy()
    sm.set_target(np.array([np.nan, 0.0]), lim)  # Ruckig refuses this input
    ref = sm.step()
    assert sm.finished and sm.error
    np.testing.assert_array_equal(ref.q, q_then)
    assert np.all(ref.dq == 0.0) and np.all(ref.ddq == 0.0)
