"""Deploy-config refusals found by the config audit: each names the file, the key really at fault and the
bad value (``exort check``, ``exort run --deploy``, the scenario loader)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from drivers.can_motor.master import CanMotorInterface
from drivers.can_motor.objects import OperatingMode
from exort.assembly.deploy_config import load_deploy
from exort.cli import main
from exort.model import RobotModel
from exort.paths import CONFIG_DIR
from exort.research.scenario import load_scenario
from hal.config_section import Section
from hal.errors import ConfigError
from hal.types import CommandMode

DEPLOY = CONFIG_DIR / "deploy"
ELBOW = "{joint: elbow_flexion,      node_id: 4, gear_ratio: 100, rated_torque: 0.15, torque_constant: 0.05, "


def edited(tmp_path: Path, old: str, new: str, base: str = "exo5_vcan_500hz.yaml") -> Path:
    text = (DEPLOY / base).read_text()
    assert old in text
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(old, new, 1))
    return path


def refusal(path: Path, **kw: Any) -> str:
    with pytest.raises(ConfigError) as info:
        load_deploy(path, enforce_bus_load=False, **kw)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and message.count(str(path)) == 1 and "\n" not in message
    return message.removeprefix(f"{path}: ")


def test_scheduler_rate_that_is_not_a_number(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = edited(tmp_path, "  rate_hz: 500\n  policy", "  rate_hz: fast\n  policy")
    assert refusal(path) == "scheduler.rate_hz: expected a number, got str 'fast'"
    assert main(["check", str(path)]) == 2  # one line, no traceback
    assert capsys.readouterr().err.strip().endswith("scheduler.rate_hz: expected a number, got str 'fast'")


@pytest.mark.parametrize(("old", "new", "message"), [
    ("node_id: 4, gear_ratio: 100", "node_id: 4, gear_ratio: -100",
     "drives[3].gear_ratio: value -100.0 is outside [0.001, inf]"),
    ("  counts_per_rev: 16384", "  counts_per_rev: 0",
     "drive_defaults.counts_per_rev: counts_per_rev must be > 0, got 0 (inherited by drives[0], shoulder_flexion)"),
    ("node_id: 4,", "node_id: 4, counts_per_rev: -4096,",
     "drives[3].counts_per_rev: counts_per_rev must be > 0, got -4096 (elbow_flexion)"),
    ("direction: -1}", "direction: 2}", "drives[4].direction: direction must be +1 or -1, got 2 (forearm_pronation)"),
    ("  mode: CST\n", "  mode: CST\n  direction: 0\n",
     "drive_defaults.direction: direction must be +1 or -1, got 0 (inherited by drives[0], shoulder_flexion)"),
])
def test_scaling_errors_name_the_key_at_fault(tmp_path: Path, old: str, new: str, message: str) -> None:
    assert refusal(edited(tmp_path, old, new)) == message


def test_a_quick_stop_that_stays_powered_is_refused_as_the_brake_command(tmp_path: Path) -> None:
    """0x605A options 5 and 6 leave the drive powered in QUICK STOP ACTIVE after the ramp: with
    brake_command quick_stop a category 0/1 stop would not end braked. Another brake command may use them."""
    path = edited(tmp_path, "  quick_stop_option: 2 ", "  quick_stop_option: 6 ")
    assert refusal(path) == (
        "drive_defaults.quick_stop_option: 0x605A option 6 keeps the drive powered in QUICK STOP ACTIVE after its "
        "ramp, so with brake_command quick_stop a category 0 or 1 stop would end powered, not braked: use option "
        "0, 1 or 2, or another brake_command (inherited by drives[0], shoulder_flexion)")
    text = path.read_text()
    path.write_text(text.replace("brake_command: quick_stop ", "brake_command: disable_voltage ", 1))
    assert {d.quick_stop_option for d in load_deploy(path, enforce_bus_load=False).drives} == {6}


def test_max_torque_beyond_the_joints_peak(tmp_path: Path, robot: RobotModel) -> None:
    path = edited(tmp_path, ELBOW + "max_torque_permille: 2666", ELBOW + "max_torque_permille: 9000")
    expected = ("drives[3].max_torque_permille: 9000 ‰ = 135 N·m exceeds elbow_flexion's peak torque 40 N·m "
                "(configs/robot/exo5.yaml): 9000 ‰ of rated_torque 0.15 N·m × gear_ratio 100; at most 2666 ‰")
    assert refusal(path, joint_names=robot.joint_names) == expected  # the default robot, as `exort check` loads
    assert refusal(path, robot=robot) == expected
    assert main(["check", str(path)]) == 2


def test_rated_torque_counts_only_through_the_max_torque(tmp_path: Path, robot: RobotModel) -> None:
    # 1.5 N·m × 100 = 150 N·m rated at the joint: 2666 ‰ of it is 399.9 N·m, beyond the 40 N·m peak
    path = edited(tmp_path, "rated_torque: 0.15,", "rated_torque: 1.5,")
    assert refusal(path, robot=robot) == (
        "drives[3].max_torque_permille: 2666 ‰ = 399.9 N·m exceeds elbow_flexion's peak torque 40 N·m "
        "(configs/robot/exo5.yaml): 2666 ‰ of rated_torque 1.5 N·m × gear_ratio 100; at most 266 ‰")
    # a motor rated above the joint's continuous 15 N·m is only a scaling unit: the max torque is what counts
    path = edited(tmp_path, ELBOW + "max_torque_permille: 2666",
                  ELBOW.replace("0.15", "0.3") + "max_torque_permille: 1333")
    assert load_deploy(path, robot=robot).drives[3].scaling.rated_torque == 0.3


def test_max_torque_from_the_defaults(tmp_path: Path, robot: RobotModel) -> None:
    path = edited(tmp_path, ", max_torque_permille: 2500, direction: -1}", ", direction: -1}")
    path.write_text(path.read_text().replace("  mode: CST\n", "  mode: CST\n  max_torque_permille: 3000\n"))
    assert refusal(path, robot=robot) == (
        "drive_defaults.max_torque_permille: 3000 ‰ = 12 N·m exceeds forearm_pronation's peak torque 10 N·m "
        "(configs/robot/exo5.yaml): 3000 ‰ of rated_torque 0.08 N·m × gear_ratio 50; at most 2500 ‰ "
        "(inherited by drives[4])")


def test_shipped_configs_are_within_the_robots_torques(robot: RobotModel) -> None:
    for path in sorted(DEPLOY.glob("exo5_*.yaml")):
        load_deploy(path, enforce_bus_load=False, robot=robot)


def plant_section(**changes: Any) -> Section:
    data = yaml.safe_load((DEPLOY / "sim.yaml").read_text())
    data["plant"].update(changes)
    return Section(data, "sim.yaml").section("plant")


@pytest.mark.parametrize(("changes", "message"), [
    ({"encoder_resolution": -0.001}, "sim.yaml: plant.encoder_resolution: -0.001 rad must be > 0 "
                                     "(0 or null: no quantisation)"),
    ({"encoder_resolution": float("nan")}, "sim.yaml: plant.encoder_resolution: nan rad must be > 0 "
                                           "(0 or null: no quantisation)"),
    ({"seed": -1}, "sim.yaml: plant.seed: must be >= 0, got -1"),
    ({"noise_q": -0.1}, "sim.yaml: plant.noise_q: value -0.1 is outside [0.0, 1.0]"),
    ({"rate_hz": 500}, "sim.yaml: plant.rate_hz: value 500.0 is outside [1000.0, 100000.0]"),
])
def test_sim_plant_refusals(changes: dict[str, Any], message: str) -> None:
    from drivers.sim_backend.build import plant_options

    with pytest.raises(ConfigError) as info:
        plant_options(plant_section(**changes), min_rate_hz=1000.0)
    assert str(info.value) == message


def test_sim_plant_options() -> None:
    from drivers.sim_backend.build import plant_options

    sec = plant_section()
    assert plant_options(sec, min_rate_hz=1000.0) == {
        "rate_hz": 5000.0, "noise_q": 0.0, "noise_dq": 0.0, "encoder_resolution": None, "seed": 0}
    sec.done()
    assert plant_options(plant_section(encoder_resolution=0), min_rate_hz=1000.0)["encoder_resolution"] is None
    assert plant_options(plant_section(encoder_resolution=1e-4), min_rate_hz=1000.0)["encoder_resolution"] == 1e-4


def test_scenario_sensor_seed(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text((CONFIG_DIR / "scenarios" / "paper_s1.yaml").read_text() + "sensors:\n  seed: -3\n")
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: sensors.seed: must be >= 0, got -3"



@pytest.mark.parametrize(("old", "new", "message"), [
    ("  mode: CST\n", "  mode: CSV\n", "drive_defaults.mode: mode CSV takes velocity commands, but exort run "
     "writes torque commands only: use mode CST (inherited by drives[0], shoulder_flexion)"),
    ("node_id: 4,", "node_id: 4, mode: CSP,", "drives[3].mode: mode CSP takes position commands, but exort run "
     "writes torque commands only: use mode CST (elbow_flexion)"),
])
def test_exort_run_refuses_drives_that_do_not_take_torque(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                          old: str, new: str, message: str) -> None:
    """``exort run`` writes torque only (the supervisor's limiter makes every command a torque command) and the
    driver's ``write()`` raises ``ValueError`` for a command of another mode than its drives': a CSV or CSP
    config is refused at load time, one line naming the file and the ``mode`` key, before any bus is opened
    (not at the first torque command, which would raise out of the real-time loop)."""
    path = edited(tmp_path, old, new)
    assert refusal(path, command_mode=CommandMode.TORQUE) == message
    args = ["run", "--backend", "can_motor", "--deploy", str(path), "--quiet", "--rerun", "off",
            "--socket", "off", "--out", str(tmp_path / "record")]
    assert main(args) == 2  # one line, no traceback
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"{path}: {message}") and "\n" not in err, err


def test_other_users_of_the_loader_may_drive_velocity_or_position(tmp_path: Path) -> None:
    """``exort emulate``, ``exort check`` and a ``CanMotorInterface`` built directly load CSV and CSP configs."""
    for mode in (OperatingMode.CSV, OperatingMode.CSP):
        path = edited(tmp_path, "  mode: CST\n", f"  mode: {mode.name}\n")
        assert load_deploy(path, enforce_bus_load=False).mode is mode


@pytest.mark.parametrize(("rate", "heartbeat", "gap"), [(5, 20, 400), (500, 20, 22), (400, 1, 5)])
def test_the_drives_consumer_time_outlasts_the_masters_heartbeat_gap(tmp_path: Path, rate: int, heartbeat: int,
                                                                      gap: int) -> None:
    """While active the master's heartbeat goes out from ``read()``, at most once a cycle: the drives' consumer
    time must exceed max(heartbeat_ms, period) + one period (send jitter), in ms. At 5 Hz with the shipped 20 ms
    heartbeat and 100 ms consumer time every drive lost the master (0x6007: quick stop) and the config loaded."""
    text = (DEPLOY / "exo5_vcan_500hz.yaml").read_text().replace("rate_hz: 500", f"rate_hz: {rate}")
    assert text.count(f"rate_hz: {rate}") == 2  # the SYNC rate and the scheduler's
    text = text.replace("  heartbeat_ms: 20\n  drive_consumer_ms: 100", f"  heartbeat_ms: {heartbeat}\n"
                        f"  drive_consumer_ms: {gap}")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    period = 1000 / rate
    assert refusal(path) == (
        f"master.drive_consumer_ms: {gap} ms must exceed max(master.heartbeat_ms {heartbeat}, the period "
        f"1000/rate_hz {period:g}) + one period = {gap} ms: while active the master's heartbeat goes out at most "
        "once a cycle, and a cycle one period late would make every drive declare the master lost")
    path.write_text(text.replace(f"drive_consumer_ms: {gap}", f"drive_consumer_ms: {gap + 1}"))
    assert load_deploy(path, enforce_bus_load=False).master.drive_consumer_ms == gap + 1


def test_the_shipped_deploy_configs_load() -> None:
    for path in sorted(DEPLOY.glob("exo5_*.yaml")):
        assert load_deploy(path, enforce_bus_load=False).master.drive_consumer_ms > 0, path


def test_a_joint_torque_sensor_is_a_per_drive_torque_source(tmp_path: Path) -> None:
    """``torque_source: joint_sensor`` marks the drive's 0x6077 as a link-side joint torque sensor: the CAN
    interface reports it per joint, so the assembly's interaction observer leaves that joint's friction out;
    any other value is refused naming the drive."""
    path = edited(tmp_path, ELBOW, ELBOW + "torque_source: joint_sensor, ")
    cfg = load_deploy(path, enforce_bus_load=False)
    assert [d.joint_torque_sensor for d in cfg.drives] == [False, False, False, True, False]
    assert CanMotorInterface(cfg).joint_torque_sensor == [False, False, False, True, False]
    assert not any(d.joint_torque_sensor for d in load_deploy(DEPLOY / "exo5_vcan_500hz.yaml",
                                                              enforce_bus_load=False).drives)
    bad = edited(tmp_path, ELBOW, ELBOW + "torque_source: strain_gauge, ")
    assert refusal(bad).startswith("drives[3].torque_source: 'strain_gauge' is not one of motor, joint_sensor")
