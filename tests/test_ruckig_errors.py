"""Ruckig's refusals reach the user as one line that says why, never "-101 is not a valid Result"."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st
from ruckig import RuckigError

from exort.model import load_robot
from exort.paths import CONFIG_DIR
from exort.trajectory.patient import load_patient
from exort.trajectory.session import load_session
from exort.trajectory.smoothing import (
    MAX_TRAJECTORY_S,
    RESULT_MEANINGS,
    Limits,
    OnlineSmoother,
    plan_move,
    ruckig_error,
)
from hal.errors import ConfigError

ROBOT = load_robot()
ONE = Limits(np.ones(1), np.ones(1), np.ones(1))


def test_a_move_longer_than_ruckigs_limit_says_so() -> None:
    with pytest.raises(ValueError) as info:
        plan_move(np.zeros(1), np.zeros(1), np.zeros(1), np.ones(1), ONE, period=1e-3,
                  min_duration=2 * MAX_TRAJECTORY_S)
    assert str(info.value) == RESULT_MEANINGS[-101]
    plan_move(np.zeros(1), np.zeros(1), np.zeros(1), np.ones(1), ONE, period=1e-3,
              min_duration=0.9 * MAX_TRAJECTORY_S)  # within the limit: planned


def test_the_online_smoother_keeps_the_meaning_of_a_refused_move() -> None:
    sm = OnlineSmoother(1, 1e-3)
    sm.reset(np.zeros(1), np.zeros(1))
    sm.set_target(np.ones(1), ONE, min_duration=2 * MAX_TRAJECTORY_S)
    ref = sm.step()
    assert sm.finished and sm.error == RESULT_MEANINGS[-101]
    assert ref.q[0] == 0.0  # it holds where it was


@given(st.integers(min_value=-10**6, max_value=10**6))
def test_every_unnamed_result_code_is_one_line(code: int) -> None:
    text = ruckig_error(ValueError(f"{code} is not a valid Result."))
    assert "\n" not in text and "not a valid Result" not in text
    assert text == RESULT_MEANINGS.get(code, f"Ruckig failed with its unknown result code {code}")


def test_ruckigs_own_message_is_cut_to_its_first_line() -> None:
    exc = RuckigError("[ruckig] error in step 1, dof: 0 input: \ninp.current_position = [0]\ninp.max_jerk = [1]\n")
    assert ruckig_error(exc) == "[ruckig] error in step 1, dof: 0"


def _write(tmp_path: Path, name: str, data: object) -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_session_too_slow_for_ruckig_names_the_patient_whose_limits_are_used(tmp_path: Path) -> None:
    data = yaml.safe_load((CONFIG_DIR / "sessions" / "shoulder_flexion.yaml").read_text())
    data["exercises"][2]["speed"] = 1e-7
    path = _write(tmp_path, "s.yaml", data)
    with pytest.raises(ConfigError) as info:
        load_session(path, load_patient("default", ROBOT))
    assert str(info.value) == (
        f"{path}: exercises[2].targets[0]: exercise 'Extension' (exercises[2]): cannot plan the move under the limits "
        f"of patient default.yaml (times the exercise's speed): {RESULT_MEANINGS[-101]}")


def test_a_duration_the_patient_cannot_meet_names_the_patients_file_and_every_limit(tmp_path: Path) -> None:
    """A patient whose jerk limit is absurdly low makes the session's 3 s quarter swing impossible: the message
    is at the session's key (the asked duration), and names the patient file whose limits refuse it."""
    patient = yaml.safe_load((CONFIG_DIR / "patients" / "default.yaml").read_text())
    patient = copy.deepcopy(patient)
    for joint in patient["joints"].values():
        joint["max_jerk"] = 1e-6
    profile = load_patient(_write(tmp_path, "stiff.yaml", patient), ROBOT)
    with pytest.raises(ConfigError) as info:
        load_session("shoulder_flexion", profile)
    msg = str(info.value)
    assert "within the limits of patient stiff.yaml (max velocity 48 deg/s, acceleration 76.8 deg/s², jerk" in msg
    assert "\n" not in msg


def test_a_start_from_a_garbage_measurement_does_not_blame_the_session_file() -> None:
    """A measured position Ruckig cannot start from (a sensor with 1e300 rad of noise) is the backend's fault:
    the error names the session and the measured position, not the session file."""
    from exort.trajectory.session import SessionReference

    session = load_session("shoulder_flexion", load_patient("default", ROBOT))
    with pytest.raises(ConfigError) as info:
        SessionReference(session).start(np.full(5, 1e300), np.zeros(5))
    msg = str(info.value)
    assert msg.startswith("session 'shoulder_flexion': cannot plan the move from the arm's measured position [1.e+300")
    assert session.source not in msg and "\n" not in msg
