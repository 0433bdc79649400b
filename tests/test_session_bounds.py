"""Every count and duration of a session file has an upper bound: beyond it, one line naming the file and key."""

from __future__ import annotations

import copy
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from exort.model import load_robot
from exort.trajectory.exercises import MAX_BLEND_S, MAX_POSTURES, MAX_REPETITIONS, MAX_TIME_S
from exort.trajectory.patient import load_patient
from exort.trajectory.session import MAX_EXERCISES, MAX_SESSION_S, MAX_STEPS, load_session
from hal.errors import ConfigError

PATIENT = load_patient("default", load_robot())
P2P: dict[str, Any] = {"name": "Curl", "kind": "point_to_point", "repetitions": 1,
                       "targets": [{"posture": {"elbow_flexion": 60}, "hold": 0.5}]}
CYCLIC: dict[str, Any] = {"name": "Swing", "kind": "cyclic", "repetitions": 1, "center": {"elbow_flexion": 60},
                          "amplitude": {"elbow_flexion": 20}, "period": 4.0}
WAYPOINTS: dict[str, Any] = {"name": "Reach", "kind": "waypoints", "repetitions": 1,
                             "waypoints": [{"posture": {"elbow_flexion": 40}}, {"posture": {"elbow_flexion": 80}}]}


def session(*exercises: dict[str, Any]) -> dict[str, Any]:
    return {"name": "b", "units": "deg", "exercises": [copy.deepcopy(e) for e in exercises]}


def load(tmp_path: Path, data: dict[str, Any]) -> float:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return load_session(path, PATIENT).duration


Edit = Callable[[dict[str, Any]], None]
CASES: list[tuple[str, dict[str, Any], Edit, str]] = [
    ("repetitions", P2P, lambda e: e.update(repetitions=MAX_REPETITIONS + 1), "exercises[0].repetitions"),
    ("repetitions 1e8", CYCLIC, lambda e: e.update(repetitions=100_000_000), "exercises[0].repetitions"),
    ("rest", P2P, lambda e: e.update(rest=MAX_TIME_S * 2), "exercises[0].rest"),
    ("hold 1e300", P2P, lambda e: e["targets"][0].update(hold=1e300), "exercises[0].targets[0].hold"),
    ("duration", P2P, lambda e: e["targets"][0].update(duration=1e9), "exercises[0].targets[0].duration"),
    ("period", CYCLIC, lambda e: e.update(period=1e6), "exercises[0].period"),
    ("blend", WAYPOINTS, lambda e: e.update(blend=MAX_BLEND_S + 1), "exercises[0].blend"),
    ("waypoint hold", WAYPOINTS, lambda e: e["waypoints"][1].update(hold=1e9), "exercises[0].waypoints[1].hold"),
    ("targets", P2P, lambda e: e.update(targets=e["targets"] * (MAX_POSTURES + 1)), "exercises[0].targets"),
]


@pytest.mark.parametrize(("what", "base", "edit", "key"), CASES, ids=[c[0] for c in CASES])
def test_a_number_beyond_its_bound_is_refused_naming_the_key(what: str, base: dict[str, Any], edit: Edit, key: str,
                                                             tmp_path: Path) -> None:
    ex = copy.deepcopy(base)
    load(tmp_path, session(ex))  # the base is valid
    edit(ex)
    with pytest.raises(ConfigError) as info:
        load(tmp_path, session(ex))
    msg = str(info.value)
    assert msg.startswith(f"{tmp_path / 's.yaml'}: {key}:"), msg
    assert "\n" not in msg


def test_a_session_at_the_bounds_of_its_exercise_loads(tmp_path: Path) -> None:
    ex = copy.deepcopy(P2P)
    ex["targets"][0].update(hold=MAX_TIME_S, duration=MAX_TIME_S)
    ex["rest"] = MAX_TIME_S
    assert load(tmp_path, session(ex)) >= 3 * MAX_TIME_S


def test_too_many_exercises_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=rf"exercises: a session needs 1 to {MAX_EXERCISES} exercises"):
        load(tmp_path, session(*[P2P] * (MAX_EXERCISES + 1)))


def test_too_many_moves_are_refused_before_they_are_planned(tmp_path: Path) -> None:
    """Each exercise within its bounds, the whole session beyond ``MAX_STEPS`` moves: refused while compiling,
    so the offline plan (about 0.25 ms a move) never starts; the message names the exercise that crosses it."""
    ex = copy.deepcopy(P2P)
    ex["targets"] = ex["targets"] * 30
    ex["repetitions"] = MAX_REPETITIONS  # 31 moves a repetition: 31,001 > MAX_STEPS
    with pytest.raises(ConfigError, match=rf"exercises\[0\]\.repetitions: .*at most {MAX_STEPS}"):
        load(tmp_path, session(ex))


def test_a_session_longer_than_the_bound_is_refused(tmp_path: Path) -> None:
    ex = copy.deepcopy(P2P)
    ex["targets"][0]["hold"] = MAX_TIME_S
    ex["repetitions"] = int(MAX_SESSION_S / MAX_TIME_S) + 1  # holds alone exceed the bound, moves are few
    with pytest.raises(ConfigError, match=rf"exercises: the session would take .* at most {MAX_SESSION_S / 3600:g} h"):
        load(tmp_path, session(ex))



def test_a_scenario_rate_the_scheduler_cannot_hold_names_the_file_and_key(tmp_path: Path) -> None:
    from exort.research.scenario import load_scenario

    path = tmp_path / "s.yaml"
    for rate in ("7.3", "6000"):
        path.write_text(f"name: x\nduration: 1.0\nrate_hz: {rate}\n"
                        "reference: {amplitude: 0.1, omega: 1.0, phase_pi: [0, 0, 0, 0, 0], offset: 0.0}\n")
        with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))}: rate_hz: "):
            load_scenario(path)
