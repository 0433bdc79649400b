"""Resuming onto a frozen session reference (``exort.loop.resume.CatchUp``): within the patient's limits, and the
handover back to the session is continuous (property-based, on random sessions paused anywhere)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_trajectory import DT, exercises, fast_patient

from exort.loop.resume import CatchUp
from exort.trajectory.reference import Reference
from exort.trajectory.session import Session, SessionReference, load_session
from exort.trajectory.smoothing import Limits


def paused_at(session: Session, cycles: int) -> tuple[SessionReference, Reference]:
    """The session run from home for ``cycles`` cycles: the reference and its (frozen) last sample."""
    ref = SessionReference(session)
    r = ref.start(session.home, np.zeros(len(session.home)))
    for _ in range(cycles):
        r = ref.next(DT)
    return ref, r


def resume(ref: SessionReference, frozen: Reference, q_arm: np.ndarray, lim: Limits, after: int = 5) -> list[Reference]:
    """Catch up from the arm held at rest at ``q_arm`` onto ``frozen``, as the runtime does (its first sample
    at t = 0, then one per period until done), then ``after`` cycles of the session."""
    cu = CatchUp(len(q_arm), lim.velocity, lim.acceleration, lim.jerk)
    assert cu.begin(q_arm, np.zeros(len(q_arm)), frozen)
    rows = [cu.next(0.0)]
    while not cu.done:
        rows.append(cu.next(DT))
        assert len(rows) < 100_000, "the catch-up did not end"
    for a in ("q", "dq", "ddq"):  # it ends exactly on the frozen state
        np.testing.assert_allclose(getattr(rows[-1], a), getattr(frozen, a), atol=1e-9)
    rows.extend(ref.next(DT) for _ in range(after))
    return rows


def check_within(rows: list[Reference], lim: Limits) -> None:
    """|q̇| ≤ v, |q̈| ≤ a at every sample; one period changes q by at most v·dt, q̇ by a·dt, q̈ by j·dt."""
    tol = 1e-6
    q, dq, ddq = (np.array([getattr(r, a) for r in rows]) for a in ("q", "dq", "ddq"))
    assert np.all(np.abs(dq) <= lim.velocity * (1 + tol)), (np.abs(dq) / lim.velocity).max()
    assert np.all(np.abs(ddq) <= lim.acceleration * (1 + tol)), (np.abs(ddq) / lim.acceleration).max()
    assert np.all(np.abs(np.diff(q, axis=0)) <= lim.velocity * DT * (1 + tol))
    assert np.all(np.abs(np.diff(dq, axis=0)) <= lim.acceleration * DT * (1 + tol))
    assert np.all(np.abs(np.diff(ddq, axis=0)) <= lim.jerk * DT * (1 + tol))


def test_a_catch_up_onto_a_reference_cruising_at_the_velocity_limit_stays_within_it(tmp_path: Path) -> None:
    """Paused mid-cruise at the limit velocity, the arm held behind: the catch-up must reach that velocity
    without going faster (or accelerating harder) than the patient's limits."""
    patient = fast_patient(tmp_path)
    lim = patient.limits
    path = tmp_path / "cruise.yaml"
    path.write_text(yaml.safe_dump({"name": "cruise", "units": "rad", "exercises": [
        {"name": "long flexion", "kind": "point_to_point", "repetitions": 1,
         "start": {"shoulder_flexion": -0.2}, "targets": [{"posture": {"shoulder_flexion": 1.7}}]}]}))
    session = load_session(path, patient, rate_hz=1 / DT)
    j = patient.joint_names.index("shoulder_flexion")
    ref, frozen = paused_at(session, session.step_cycles[0] + session.step_cycles[1] // 2)
    assert abs(frozen.dq[j]) > 0.99 * lim.velocity[j]  # cruising (the move is long enough to reach it)
    q_arm = frozen.q.copy()
    q_arm[j] -= 0.6  # held well behind the frozen reference: the catch-up has to go faster than it
    check_within(resume(ref, frozen, q_arm, lim), lim)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(exs=st.lists(exercises(), min_size=1, max_size=2), when=st.floats(0.0, 1.0),
       offset=st.lists(st.floats(-0.15, 0.15), min_size=5, max_size=5))
def test_a_catch_up_from_anywhere_near_stays_within_the_limits_and_hands_over_smoothly(
    tmp_path: Path, exs: list[dict[str, object]], when: float, offset: list[float]
) -> None:
    patient = fast_patient(tmp_path)
    path = tmp_path / "random.yaml"
    path.write_text(yaml.safe_dump({"name": "random", "units": "rad", "exercises": exs}))
    session = load_session(path, patient, rate_hz=1 / DT)
    ref, frozen = paused_at(session, round(when * (sum(session.step_cycles) - 10)))
    lo, hi = patient.range_of_motion[:, 0], patient.range_of_motion[:, 1]
    q_arm = np.clip(frozen.q + np.array(offset), lo, hi)  # where a stop left the arm, held at rest
    check_within(resume(ref, frozen, q_arm, patient.limits), patient.limits)


def test_a_state_ruckig_cannot_take_is_a_refusal_not_an_exception() -> None:
    """The catch-up is planned inside the control cycle: a non-finite or absurd measured state (a sensor
    glitch the monitors trip on) makes ``begin`` refuse (False, done), never raise out of the loop."""
    n = 5
    catchup = CatchUp(n, np.ones(n), np.full(n, 5.0), np.full(n, 50.0))
    target = Reference.hold(np.zeros(n))
    for q, dq in ((np.full(n, np.nan), np.zeros(n)), (np.zeros(n), np.full(n, 1e5))):
        assert catchup.begin(q, dq, target) is False
        assert catchup.done and not catchup.ok
    assert catchup.begin(np.full(n, 0.1), np.zeros(n), target)  # and it plans again afterwards
