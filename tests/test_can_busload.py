"""Bus-load planning, the deploy config loader's errors and ``exort check``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drivers.can_motor.busload import frame_bits, plan_bus_load
from exort.assembly.deploy_config import load_deploy
from exort.cli import main
from exort.model import RobotModel
from exort.paths import CONFIG_DIR
from hal.errors import ConfigError

DEPLOY = CONFIG_DIR / "deploy"


def test_frame_bits_with_worst_case_stuffing() -> None:
    # 47 + 8n bits, plus ⌊(34 + 8n − 1)/4⌋ stuff bits over SOF..CRC
    assert frame_bits(0) == 47 + 8
    assert frame_bits(1) == 55 + 10
    assert frame_bits(4) == 79 + 16
    assert frame_bits(8) == 111 + 24
    assert frame_bits(8, stuffing=False) == 111
    assert frame_bits(8, extended=True) == 131 + 29
    with pytest.raises(ValueError):
        frame_bits(9)


def test_five_drives_fit_500_hz_not_1_khz() -> None:
    ok = plan_bus_load(load_deploy(DEPLOY / "exo5_vcan_500hz.yaml"))
    # SYNC + 5 × (4-byte RPDO + 8-byte TPDO)
    assert ok.bits_per_cycle == frame_bits(0) + 5 * (frame_bits(4) + frame_bits(8))
    assert ok.background_bps == pytest.approx(6 * frame_bits(1) * 50)  # six heartbeats at 20 ms
    assert ok.fits and 0.5 < ok.load < 0.7
    assert 500 < ok.max_rate_hz < 1000
    assert ok.load_at(ok.max_rate_hz) == pytest.approx(0.70)
    with pytest.raises(ConfigError, match=r"bus load 122.4% at 1000 Hz exceeds the allowed 70%.*565 Hz"):
        load_deploy(DEPLOY / "exo5_vcan_1khz.yaml")
    refused = plan_bus_load(load_deploy(DEPLOY / "exo5_vcan_1khz.yaml", enforce_bus_load=False))
    assert not refused.fits and refused.max_rate_hz == pytest.approx(ok.max_rate_hz)
    full = plan_bus_load(load_deploy(DEPLOY / "exo5_can0_full_400hz.yaml"))
    assert full.fits and full.max_rate_hz < 500  # velocity mapped: a second TPDO per drive


def test_exort_check(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(DEPLOY / "exo5_vcan_500hz.yaml")]) == 0
    out = capsys.readouterr().out
    assert "bus load at 500 Hz: 62.2% (allowed 70%)" in out and "verdict: fits" in out
    assert "0x181    8   135       1.00  TPDO1 node 1 (shoulder_flexion): statusword, position, torque" in out
    assert ": valid" in out.splitlines()[0]
    assert main(["check", str(DEPLOY / "exo5_vcan_500hz.yaml"), str(DEPLOY / "exo5_vcan_1khz.yaml")]) == 1
    captured = capsys.readouterr()
    assert "REFUSED" in captured.out and "exo5_vcan_1khz.yaml: 5 drives, CST, socketcan/vcan0: well-formed, but " \
        "its bus load is refused" in captured.out
    assert "exo5_vcan_1khz.yaml: rate_hz 1000: bus load 122.4% exceeds the allowed 70%; the highest feasible " \
        "rate is 565 Hz" in captured.err  # the refusal also on stderr, naming the file and the key


BAD = [
    ("  channel: exort\n", "  channel: exort\n  bitrat: 500000\n", "bus.bitrat: unknown key (did you mean 'bitrate'?)"),
    ("  bitrate: 1000000", "  bitrate: 600000", "bus.bitrate: 600000 is not a CANopen bitrate"),
    ("node_id: 2,", "node_id: 1,", "drives[1]: node id 1 is used by shoulder_flexion and shoulder_abduction"),
    ("  heartbeat_timeout_ms: 60", "  heartbeat_timeout_ms: 20",
     "drive_defaults.heartbeat_timeout_ms: 20 ms must exceed"),
    ("  drive_consumer_ms: 100", "  drive_consumer_ms: 10", "master.drive_consumer_ms: 10 ms must exceed"),
    ("    tpdo: [[statusword, position, torque]]", "    tpdo: [[statusword, position, velocity]]",
     "drive_defaults.pdo.rpdo/tpdo: PDO 0x181 maps 10 bytes"),
    ("    tpdo: [[statusword, position, torque]]", "    tpdo: [[position, torque]]", "must map 'statusword'"),
    ("max_torque_permille: 2500}", "max_torque_permille: 2500, mode: CSV}", "a JointCommand carries one mode"),
    ("  eds: exort_cia402_drive.eds", "  eds: nosuch.eds", "drive_defaults.eds: EDS file 'nosuch.eds' not found"),
    ("  rate_hz: 500\n  policy", "  rate_hz: 400\n  policy", "scheduler: scheduler.rate_hz 400 differs"),
    ("direction: -1", "direction: 2", "direction must be +1 or -1"),
]


@pytest.mark.parametrize(("old", "new", "message"), BAD)
def test_config_errors_name_the_file_and_key(tmp_path: Path, old: str, new: str, message: str) -> None:
    text = (DEPLOY / "exo5_virtual.yaml").read_text()
    assert old in text
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError) as info:
        load_deploy(path)
    assert str(path) in str(info.value)
    assert message in str(info.value)


def test_joint_order_must_match_the_robot(robot: object) -> None:
    names = ["shoulder_abduction", "shoulder_flexion", "shoulder_rotation", "elbow_flexion", "forearm_pronation"]
    with pytest.raises(ConfigError, match="same names, same order"):
        load_deploy(DEPLOY / "exo5_virtual.yaml", joint_names=names)


def test_the_can_factory_builds_the_driver_and_refuses_an_overloaded_bus(robot: RobotModel) -> None:
    from exort.assembly.build import plan_driver
    from hal.factory import JointsSpec

    plan = plan_driver("can_motor", str(DEPLOY / "exo5_virtual.yaml"), robot).plan
    joints = plan.build(JointsSpec(tuple(robot.joint_names), 1.0 / plan.rate_hz, "wall", np.zeros(robot.n)))
    assert joints.joint_names == robot.joint_names and joints.period_s == pytest.approx(0.002)  # type: ignore[attr-defined]
    joints.shutdown()
    with pytest.raises(ConfigError, match="exceeds the allowed 70%"):
        plan_driver("can_motor", str(DEPLOY / "exo5_vcan_1khz.yaml"), robot)
