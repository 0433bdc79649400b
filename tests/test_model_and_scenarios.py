"""Robot model loading, scenario references and config errors that name the file and key."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from exort.model import RobotModel, load_robot
from exort.paths import CONFIG_DIR
from exort.research.scenario import load_scenario
from hal.errors import ConfigError


def test_model_has_the_five_joints_and_armature_in_the_mass_matrix(robot: RobotModel) -> None:
    assert robot.joint_names == ["shoulder_flexion", "shoulder_abduction", "shoulder_rotation",
                                 "elbow_flexion", "forearm_pronation"]
    q = np.array([0.3, 0.2, -0.1, 1.2, 0.4])
    M = robot.mass_matrix(q)
    assert np.allclose(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
    bare = robot.model.copy()
    bare.armature = np.zeros(5)
    import pinocchio as pin

    M0 = pin.crba(bare, bare.createData(), q)
    assert np.allclose(np.diag(M) - np.diag(M0), robot.armature)


def test_human_segment_masses_follow_winter_for_a_75kg_adult(robot: RobotModel) -> None:
    # upper arm 0.028 M, forearm 0.016 M, hand 0.006 M (Winter 2009, Table 4.1), plus 5.0 kg of exoskeleton
    arm_mass = sum(i.mass for i in robot.model.inertias[1:])
    assert math.isclose(arm_mass, 75 * (0.028 + 0.016 + 0.006) + 1.2 + 1.0 + 1.5 + 0.8 + 0.5, rel_tol=1e-9)


def _copy_robot(tmp_path: Path) -> Path:
    for f in ("exo5.yaml", "exo5.urdf"):
        shutil.copy(CONFIG_DIR / "robot" / f, tmp_path / f)
    return tmp_path / "exo5.yaml"


def test_urdf_and_yaml_limits_must_agree(tmp_path: Path) -> None:
    path = _copy_robot(tmp_path)
    path.write_text(path.read_text().replace("torque_peak: 40.0", "torque_peak: 45.0"))
    with pytest.raises(ConfigError, match=r"exo5.yaml: joints\[3\].*elbow_flexion.*differ"):
        load_robot(path)


def test_unknown_robot_key_is_refused_with_a_suggestion(tmp_path: Path) -> None:
    path = _copy_robot(tmp_path)
    path.write_text(path.read_text().replace("viscous_friction: 0.30", "viscous_frction: 0.30", 1))
    expected = r"joints\[2\]\.viscous_friction: missing required key \(is 'viscous_frction' a typo"
    with pytest.raises(ConfigError, match=expected):
        load_robot(path)


def test_scenario_reference_derivatives_are_consistent() -> None:
    ref = load_scenario("paper_s2").reference
    t, h = 1.234, 1e-5
    a, b, c = ref.sample(t - h), ref.sample(t), ref.sample(t + h)
    assert np.allclose((c.q - a.q) / (2 * h), b.dq, atol=1e-7)
    assert np.allclose((c.dq - a.dq) / (2 * h), b.ddq, atol=1e-7)
    assert np.allclose((c.ddq - a.ddq) / (2 * h), b.dddq, atol=1e-7)


def test_paper_scenarios_match_the_printed_values() -> None:
    s1, s2 = load_scenario("paper_s1"), load_scenario("paper_s2")
    phases = np.array([1, 2, 3, 4, 6]) * math.pi / 5
    assert np.allclose(s1.reference.sample(0.0).q, np.sin(phases))
    assert np.allclose(s2.reference.sample(2.0).q, 3 * np.sin(0.8 * 2.0 + phases))
    assert np.allclose(s2.q0, [0.8, 0.8, -2, -2, 0.2]) and np.allclose(s2.dq0, [-0.8, -0.8, 2, 2, -0.2])
    assert not s2.disturbance_torque(4.999).any()
    f = 5 * np.sin(3 * 6.0 + np.array([0, 2, 3, 4, 6]) * math.pi / 5)
    assert np.allclose(s2.disturbance_torque(6.0), -f)  # the paper's +f on the left-hand side
    assert s2.length_scale == 1.2 and s1.length_scale == 1.0
    assert s1.duration == s2.duration == 20.0 and s1.rate_hz == 1000.0


def _exort(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "exort", *args], capture_output=True, text=True, timeout=120)


def test_bad_scenario_key_is_one_line_naming_file_and_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text((CONFIG_DIR / "scenarios" / "paper_s1.yaml").read_text().replace("omega: 1.0", "omgea: 1.0"))
    res = _exort("compare", str(bad), "--controllers", "pd_gravity")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.yaml: reference" in lines[0] and "omega" in lines[0]


def test_unknown_controller_is_refused_before_simulating() -> None:
    res = _exort("compare", "paper_s1", "--controllers", "pd_gravity,nonesuch")
    assert res.returncode == 2 and "unknown controller 'nonesuch'" in res.stderr and "Traceback" not in res.stderr


def test_compare_writes_json_table_and_figures(tmp_path: Path) -> None:
    short = tmp_path / "short.yaml"
    text = (CONFIG_DIR / "scenarios" / "paper_s1.yaml").read_text()
    short.write_text(text.replace("duration: 20.0", "duration: 1.0"))
    res = _exort("compare", str(short), "--controllers", "pd_gravity,computed_torque",
                 "--out", str(tmp_path / "out"), "--json", str(tmp_path / "s.json"))
    assert res.returncode == 0, res.stderr
    import json

    data = json.loads((tmp_path / "s.json").read_text())
    assert data["scenario"] == "paper_s1"
    for name in ("pd_gravity", "computed_torque"):
        row = data["controllers"][name]
        assert set(row) >= {"ISE", "ITSE", "CE", "ACM", "TV", "diverged"} and row["diverged"] is False
    for fig in ("x3", "x5", "u3", "u5", "e3", "e5"):
        assert (tmp_path / "out" / f"{fig}.png").stat().st_size > 10_000
    assert "| pd_gravity |" in (tmp_path / "out" / "table.md").read_text()
