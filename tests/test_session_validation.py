"""Session and patient validation: refusals name the file, the key, the exercise, the joint and the value."""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from exort.model import load_robot
from exort.paths import CONFIG_DIR
from exort.trajectory.patient import PatientProfile, load_patient
from exort.trajectory.session import load_session
from hal.errors import ConfigError

ROBOT = load_robot()
PATIENT = load_patient("default", ROBOT)  # units deg; elbow_flexion range [10, 130] deg

BASE: dict[str, Any] = {
    "name": "t",
    "units": "deg",
    "exercises": [
        {"name": "Elbow curls", "kind": "point_to_point", "repetitions": 1,
         "targets": [{"posture": {"elbow_flexion": 90}, "hold": 0.5}]},
        {"name": "Forearm swing", "kind": "cyclic", "repetitions": 1,
         "center": {"elbow_flexion": 90}, "amplitude": {"forearm_pronation": 30}, "period": 6.0},
        {"name": "Reach", "kind": "waypoints", "repetitions": 1,
         "waypoints": [{"posture": {"shoulder_flexion": 20}}, {"posture": {"shoulder_flexion": 60}}]},
    ],
}


def write(tmp_path: Path, data: dict[str, Any], name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def refused(tmp_path: Path, data: dict[str, Any], patient: PatientProfile = PATIENT) -> str:
    path = write(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_session(path, patient)
    msg = str(info.value)
    assert msg.startswith(str(path)), msg  # names the file first
    assert "\n" not in msg  # one line for the CLI
    return msg


def test_the_base_session_and_every_shipped_session_load(tmp_path: Path) -> None:
    s = load_session(write(tmp_path, BASE), PATIENT)
    assert [e.kind for e in s.exercises] == ["point_to_point", "cyclic", "waypoints"]
    assert s.duration > 0
    for path in sorted((CONFIG_DIR / "sessions").glob("*.yaml")):
        assert load_session(path, PATIENT).repetitions > 0


def test_posture_outside_the_range_of_motion_names_exercise_joint_and_value(tmp_path: Path) -> None:
    data = copy.deepcopy(BASE)
    data["exercises"][0]["targets"][0]["posture"]["elbow_flexion"] = 150
    msg = refused(tmp_path, data)
    assert "exercises[0].targets[0].posture.elbow_flexion" in msg
    assert "exercise 'Elbow curls'" in msg and "joint elbow_flexion" in msg
    assert "150 deg" in msg and "[10 deg, 130 deg]" in msg


def test_cyclic_amplitude_leaving_the_range_is_refused(tmp_path: Path) -> None:
    data = copy.deepcopy(BASE)
    data["exercises"][1]["amplitude"] = {"forearm_pronation": 70}  # ±70 around 0, range ±60
    msg = refused(tmp_path, data)
    assert "exercises[1].amplitude" in msg and "Forearm swing" in msg
    assert "forearm_pronation" in msg and "70 deg" in msg


def test_a_period_faster_than_the_patient_allows_is_refused(tmp_path: Path) -> None:
    data = copy.deepcopy(BASE)
    data["exercises"][1]["period"] = 1.0
    msg = refused(tmp_path, data)
    assert "exercises[1].period" in msg and "joint forearm_pronation" in msg
    assert re.search(r"takes at least [\d.]+ s within the limits of patient default.yaml \(max velocity", msg)


def test_speed_above_the_patients_limits_is_refused(tmp_path: Path) -> None:
    data = copy.deepcopy(BASE)
    data["exercises"][2]["speed"] = 1.5
    msg = refused(tmp_path, data)
    assert "exercises[2].speed" in msg and "1.5 would exceed the patient's limits" in msg


def test_an_approach_that_would_overshoot_the_range_is_refused_at_start(tmp_path: Path) -> None:
    """The start move begins from the measured state; arriving fast toward a limit would carry the arm out."""
    import numpy as np

    from exort.trajectory.session import SessionReference

    session = load_session(write(tmp_path, BASE), PATIENT)
    ref = SessionReference(session)
    q = session.home.copy()
    j = PATIENT.joint_names.index("forearm_pronation")
    q[j] = np.radians(55.0)
    dq = np.zeros(len(q))
    dq[j] = np.radians(60.0)  # heading for the +60 deg limit at 60 deg/s
    with pytest.raises(ConfigError, match=r"would reach 6\d.* deg at joint forearm_pronation, outside the range"):
        ref.start(q, dq)
    ref.start(session.home, np.zeros(len(q)))  # from rest inside the range it starts


def test_typo_in_a_key_is_refused_with_a_suggestion(tmp_path: Path) -> None:
    data = copy.deepcopy(BASE)
    data["exercises"][0]["repetitons"] = data["exercises"][0].pop("repetitions")
    msg = refused(tmp_path, data)
    assert "exercises[0].repetitions: missing required key" in msg
    data = copy.deepcopy(BASE)
    data["exercises"][0]["targets"][0]["hodl"] = 1.0
    msg = refused(tmp_path, data)
    assert "exercises[0].targets[0].hodl: unknown key (did you mean 'hold'?)" in msg


def test_unknown_joint_and_wrong_types_are_refused(tmp_path: Path) -> None:
    data = copy.deepcopy(BASE)
    data["exercises"][0]["targets"][0]["posture"] = {"elbow_flexon": 90}
    assert "posture.elbow_flexon: unknown key (did you mean 'elbow_flexion'?)" in refused(tmp_path, data)
    data = copy.deepcopy(BASE)
    data["exercises"][0]["repetitions"] = "five"
    assert "exercises[0].repetitions: expected an integer, got str 'five'" in refused(tmp_path, data)
    data = copy.deepcopy(BASE)
    data["exercises"][0]["kind"] = "yoga"
    assert "exercises[0].kind: 'yoga' is not one of point_to_point, cyclic, waypoints" in refused(tmp_path, data)
    data = copy.deepcopy(BASE)
    data["exercises"][0]["repetitions"] = 0
    assert "must be from 1 to 1000, not 0" in refused(tmp_path, data)


def test_malformed_yaml_and_missing_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nexercises: [\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: line \d+"):
        load_session(bad, PATIENT)
    with pytest.raises(ConfigError, match="no such session file; shipped sessions: elbow_forearm"):
        load_session(tmp_path / "nope.yaml", PATIENT)
    with pytest.raises(ConfigError, match="needs 1 to 100 exercises, not 0"):
        load_session(write(tmp_path, {"name": "x", "exercises": []}), PATIENT)


# ---- patient profiles ------------------------------------------------------------------------------
def patient_data() -> dict[str, Any]:
    return yaml.safe_load((CONFIG_DIR / "patients" / "default.yaml").read_text())


def patient_refused(tmp_path: Path, data: dict[str, Any]) -> str:
    p = write(tmp_path, data, "patient.yaml")
    with pytest.raises(ConfigError) as info:
        load_patient(p, ROBOT)
    assert str(info.value).startswith(str(p))
    return str(info.value)


def test_patient_range_beyond_the_mechanical_limits_is_refused(tmp_path: Path) -> None:
    data = patient_data()
    data["joints"]["elbow_flexion"]["range"] = [10, 160]
    msg = patient_refused(tmp_path, data)
    assert "joints.elbow_flexion.range" in msg and "leaves the robot's mechanical limits [0, 145" in msg


def test_patient_velocity_above_the_actuator_and_missing_joints_are_refused(tmp_path: Path) -> None:
    data = patient_data()
    data["joints"]["forearm_pronation"]["max_velocity"] = 500
    assert "max_velocity: 500 deg/s exceeds the actuator's limit" in patient_refused(tmp_path, data)
    data = patient_data()
    del data["joints"]["shoulder_rotation"]
    assert "missing joint(s) shoulder_rotation" in patient_refused(tmp_path, data)
    data = patient_data()
    data["rest"]["elbow_flexion"] = 5
    assert "rest.elbow_flexion: 5 deg is outside the patient's range of motion" in patient_refused(tmp_path, data)
    data = patient_data()
    data["speed_scale"] = 1.5
    assert "speed_scale: value 1.5 is outside [0.0, 1.0]" in patient_refused(tmp_path, data)


def test_patient_acceleration_beyond_the_actuator_is_refused(tmp_path: Path) -> None:
    """``actuator_acceleration`` is (τ_peak − |g|) / M_ii at the least favourable grid pose: at that
    acceleration of one joint from rest, RNEA's torque for it stays within the peak at every grid pose, and
    1 % more exceeds it at some pose. A profile asking more is refused, naming the joint and the value."""
    import itertools

    import numpy as np
    import pinocchio as pin

    from exort.trajectory.patient import actuator_acceleration

    rom = PATIENT.range_of_motion
    least = actuator_acceleration(ROBOT, rom)
    data = ROBOT.model.createData()
    poses = [np.array(q) for q in itertools.product(*(np.linspace(lo, hi, 3) for lo, hi in rom))]

    def need(i: int, a: float, q: np.ndarray) -> float:  # |τ_i| to accelerate joint i at ±a from rest at q
        ddq = np.zeros(ROBOT.n)
        ddq[i] = a
        zero = np.zeros(ROBOT.n)
        return max(abs(pin.rnea(ROBOT.model, data, q, zero, sign * ddq)[i]) for sign in (1.0, -1.0))

    for i in range(ROBOT.n):
        assert max(need(i, least[i], q) for q in poses) <= ROBOT.torque_peak[i] * (1 + 1e-9)
        assert max(need(i, 1.01 * least[i], q) for q in poses) > ROBOT.torque_peak[i]
    assert (PATIENT.base_limits.acceleration < least).all()  # the shipped profile is well within
    data_ = patient_data()
    data_["joints"]["shoulder_flexion"]["max_acceleration"] = 5000
    msg = patient_refused(tmp_path, data_)
    assert re.search(r"joints\.shoulder_flexion\.max_acceleration: 5000 deg/s² is more than the actuator can give: "
                     r"with its peak torque 60 N·m, less what gravity takes, it accelerates this joint at "
                     r"\d+(\.\d+)? deg/s² at the least favourable pose", msg), msg


def _set(path: str, value: Any) -> Any:
    """An edit of ``patient_data()``: set the dotted ``path`` to ``value``."""
    def edit(data: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        for key in parents:
            data = data[key]
        data[last] = value
    return edit


def _rename_rest_elbow(data: dict[str, Any]) -> None:
    data["rest"]["elbow"] = data["rest"].pop("elbow_flexion")


@pytest.mark.parametrize(("edit", "message"), [
    (_set("speed_scale", 0.0), "speed_scale: value 0 must be > 0"),
    (_set("joints.elbow_flexion.max_velocity", 0), "joints.elbow_flexion.max_velocity: value 0 must be > 0"),
    (_rename_rest_elbow, "rest.elbow: unknown key (did you mean 'elbow_flexion'?)"),
    (_set("joints.elbow_flexion.range", 130), "joints.elbow_flexion.range: expected a list, got int 130"),
])
def test_a_patient_error_names_the_key_and_the_value(edit: Any, message: str, tmp_path: Path) -> None:
    data = patient_data()
    edit(data)
    assert message in patient_refused(tmp_path, data)


def test_a_session_valid_for_one_patient_is_refused_for_a_stiffer_one(tmp_path: Path) -> None:
    data = patient_data()
    data["joints"]["elbow_flexion"]["range"] = [10, 80]  # elbow contracture
    data["rest"]["elbow_flexion"] = 30
    stiff = load_patient(write(tmp_path, data, "stiff.yaml"), ROBOT)
    msg = refused(tmp_path, BASE, stiff)
    assert "joint elbow_flexion: 90 deg is outside the patient's range of motion [10 deg, 80 deg]" in msg
