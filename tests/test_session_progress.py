"""Session progress read by the live display and telemetry: the planned time left counts down with the run,
holds and rests included, from any start pose."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from test_trajectory import DT, fast_patient

from exort.trajectory.session import SessionReference, load_session

SESSION = {"name": "progress", "units": "rad", "exercises": [
    {"name": "curl", "kind": "point_to_point", "repetitions": 2, "rest": 0.3,
     "targets": [{"posture": {"elbow_flexion": 1.8}, "hold": 0.4}, {"posture": {"elbow_flexion": 0.6}}]},
    {"name": "swing", "kind": "cyclic", "repetitions": 2, "rest": 0.2, "speed": 0.8,
     "center": {"forearm_pronation": 0.0}, "amplitude": {"forearm_pronation": 0.4}, "period": 2.0},
    {"name": "reach", "kind": "waypoints", "repetitions": 1, "blend": 0.2, "rest": 0.1, "waypoints": [
        {"posture": {"shoulder_flexion": 0.2}, "hold": 0.2}, {"posture": {"shoulder_flexion": 0.9}},
        {"posture": {"shoulder_flexion": 1.3, "elbow_flexion": 1.5}, "hold": 0.3}]},
]}


@pytest.mark.parametrize("start", ["home", "elsewhere"])
def test_the_time_left_counts_down_with_the_run_holds_included(tmp_path: Path, start: str) -> None:
    """Every step of the online run takes its planned cycles to ±1 (Ruckig's online clock accumulates dt),
    and the start move from wherever the arm is is planned when it starts. So at every cycle the time left
    is the cycles really left to within one period per step still to come, it never goes up, and it is 0
    exactly when the session is done."""
    patient = fast_patient(tmp_path)
    path = tmp_path / "progress.yaml"
    path.write_text(yaml.safe_dump(SESSION))
    session = load_session(path, patient, rate_hz=1 / DT)
    ref = SessionReference(session)
    lo, hi = patient.range_of_motion[:, 0], patient.range_of_motion[:, 1]
    q0 = session.home if start == "home" else lo + 0.3 * (hi - lo)
    ref.start(q0, np.zeros(len(q0)))
    left, segment = [ref.remaining_s], [ref.segment]
    while not ref.done:
        ref.next(DT)
        left.append(ref.remaining_s)
        segment.append(ref.segment)
        assert len(left) < 10 * sum(session.step_cycles), "the session did not finish"
    remaining = np.array(left)
    true_left = (len(left) - 1 - np.arange(len(left))) * DT
    steps_to_come = len(session.steps) - np.array(segment)
    assert np.all(np.abs(remaining - true_left) <= steps_to_come * DT + 1e-9), \
        np.abs(remaining - true_left - steps_to_come * DT).max()
    assert np.all(np.diff(remaining) <= 1e-9)  # never up: a hold or a new move is no surprise
    assert remaining[-1] == 0.0 and remaining[-2] > 0.0
