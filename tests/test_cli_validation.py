"""Bad command-line values, output paths and config values are refused up front, as one line naming the
option or key and the value.

Each CLI refusal must come before any work: the functions that would simulate, sweep, tune or run a
session are replaced by ones that fail the test if they are called, and no session record may be created."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from exort.cli import main
from exort.model import RobotModel
from hal.errors import ConfigError

SHORT_SESSION = """\
name: short
units: deg
home: {shoulder_flexion: 10, shoulder_abduction: 10, shoulder_rotation: 0, elbow_flexion: 30, forearm_pronation: 0}
exercises:
  - name: "Elbow flexion"
    kind: point_to_point
    repetitions: 1
    rest: 0.2
    start: {elbow_flexion: 30}
    targets:
      - {posture: {elbow_flexion: 50}, hold: 0.2, duration: 1.5}
"""


def _no_work(*_args: Any, **_kwargs: Any) -> Any:
    raise AssertionError("work started before the bad value was refused")


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every command's work (build and run a session, simulate, sweep, tune, replay, report) fails the test."""
    import exort.commands.run
    import exort.records.replay
    import exort.records.report
    import exort.research.compare
    import exort.research.sweep
    import exort.research.tuning

    monkeypatch.setattr(exort.commands.run, "assemble", _no_work)
    monkeypatch.setattr(exort.research.compare, "run_comparison", _no_work)
    monkeypatch.setattr(exort.research.sweep, "run_sweep", _no_work)
    monkeypatch.setattr(exort.research.tuning, "tune", _no_work)
    monkeypatch.setattr(exort.records.replay, "replay", _no_work)
    monkeypatch.setattr(exort.records.replay, "read_recorded_session", _no_work)
    monkeypatch.setattr(exort.records.report, "write_report", _no_work)


def _refused(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == f"exort {argv[0]}: error: {message}\n", err


RUN = ["run", "--fast", "--quiet", "--rerun", "off", "--session", "shoulder_flexion"]


def test_run_refuses_bad_output_paths_and_hold_before_any_work(
        no_work: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a_file = tmp_path / "a_file.yaml"
    a_file.write_text("keep: me\n")
    rec, js = tmp_path / "rec", tmp_path / "s.json"
    _refused([*RUN, "--out", str(a_file), "--json", str(js)], f"--out {a_file}: exists and is not a folder", capsys)
    _refused([*RUN, "--out", str(a_file / "rec"), "--json", str(js)],
             f"--out {a_file / 'rec'}: {a_file} exists and is not a folder", capsys)
    _refused([*RUN, "--out", str(rec), "--json", str(tmp_path / "nodir" / "sub" / "s.json")],
             f"--json {tmp_path / 'nodir' / 'sub' / 's.json'}: folder {tmp_path / 'nodir' / 'sub'} does not exist",
             capsys)
    _refused([*RUN, "--out", str(rec), "--json", str(tmp_path)], f"--json {tmp_path}: is a folder; give a file name",
             capsys)
    _refused([*RUN, "--out", str(rec), "--hold", "-1"], "--hold -1: must be in [0, 60]", capsys)
    _refused([*RUN, "--out", str(rec), "--hold", "nan"], "--hold nan: must be finite and in [0, 60]", capsys)
    _refused([*RUN, "--out", str(rec), "--can-log", str(tmp_path / "nodir" / "bus.log")],
             f"--can-log {tmp_path / 'nodir' / 'bus.log'}: folder {tmp_path / 'nodir'} does not exist", capsys)
    assert a_file.read_text() == "keep: me\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file.yaml"]  # no record, no folder made


def test_run_refuses_a_socket_whose_folder_is_missing_and_creates_nothing(
        no_work: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sock = tmp_path / "nonexistent" / "dir" / "ctl.sock"
    _refused([*RUN, "--out", str(tmp_path / "rec"), "--socket", str(sock)],
             f"--socket {sock}: folder {sock.parent} does not exist (it is not created)", capsys)
    open_dir = tmp_path / "open"
    open_dir.mkdir(mode=0o755)
    open_dir.chmod(0o755)
    _refused([*RUN, "--out", str(tmp_path / "rec"), "--socket", str(open_dir / "ctl.sock")],
             f"--socket {open_dir / 'ctl.sock'}: control socket directory {open_dir} has mode 0755; it must be 0700 "
             f"(chmod 700 {open_dir})", capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["open"]


def test_run_writes_its_json_into_the_record_directory_it_creates(tmp_path: Path) -> None:
    """``--json`` may name a file in the ``--out`` folder, which the run itself creates."""
    session = tmp_path / "short.yaml"
    session.write_text(SHORT_SESSION)
    rec = tmp_path / "rec"
    assert main(["run", "--fast", "--quiet", "--rerun", "off", "--session", str(session), "--out", str(rec),
                 "--json", str(rec / "s.json")]) == 0
    assert (rec / "s.json").is_file()


def test_compare_refuses_a_bandwidth_that_is_not_a_positive_number(
        no_work: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for bad in ("0", "-3", "nan"):
        _refused(["compare", "paper_s1", "--bandwidth", bad, "--out", str(tmp_path / "o")],
                 f"--bandwidth {float(bad):g}: must be {'' if bad != 'nan' else 'finite and '}>= 0.001", capsys)


def test_compare_and_simulate_refuse_bad_outputs_and_an_empty_controller_list(
        no_work: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    out = tmp_path / "out"
    _refused(["compare", "paper_s1", "--controllers", "", "--out", str(out)],
             "--controllers '': no controller names; give a comma-separated list, e.g. pd_gravity,smc", capsys)
    _refused(["compare", "paper_s1", "--controllers", " , ", "--out", str(out)],
             "--controllers ' , ': no controller names; give a comma-separated list, e.g. pd_gravity,smc", capsys)
    _refused(["compare", "paper_s1", "--controllers", "pd_gravity", "--out", str(a_file)],
             f"--out {a_file}: exists and is not a folder", capsys)
    _refused(["compare", "paper_s1", "--controllers", "pd_gravity", "--out", str(out), "--json", str(tmp_path)],
             f"--json {tmp_path}: is a folder; give a file name", capsys)
    _refused(["simulate", "paper_s1", "--controller", "pd_gravity", "--out", str(out),
              "--json", str(a_file / "s.json")], f"--json {a_file / 's.json'}: {a_file} exists and is not a folder",
             capsys)
    assert not out.exists()


def test_sweep_and_tune_refuse_bad_workers_controllers_and_outputs(
        no_work: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    out = tmp_path / "out"
    _refused(["sweep", "paper_s1", "--samples", "1", "--workers", "0", "--out", str(out)],
             "--workers 0: must be in [1, 1024]", capsys)
    _refused(["sweep", "paper_s1", "--samples", "0", "--workers", "1", "--out", str(out)],
             "--samples 0: must be in [1, 100000]", capsys)
    _refused(["sweep", "paper_s1", "--samples", "1", "--workers", "1", "--controllers", "", "--out", str(out)],
             "--controllers '': no controller names; give a comma-separated list, e.g. pd_gravity,smc", capsys)
    _refused(["sweep", "paper_s1", "--samples", "1", "--workers", "1", "--out", str(a_file)],
             f"--out {a_file}: exists and is not a folder", capsys)
    _refused(["tune", "paper_s1", "--controller", "smc", "--population", "5", "--generations", "1",
              "--workers", "0", "--out", str(tmp_path / "t.yaml")], "--workers 0: must be in [1, 1024]", capsys)
    _refused(["tune", "paper_s1", "--controller", "smc", "--population", "5", "--generations", "1",
              "--workers", "1", "--out", str(tmp_path)], f"--out {tmp_path}: is a folder; give a file name", capsys)
    _refused(["tune", "paper_s1", "--controller", "smc", "--population", "3"], "--population 3: must be in [5, 1000]",
             capsys)
    _refused(["tune", "paper_s1", "--controller", "smc", "--generations", "0"],
             "--generations 0: must be in [1, 1000]", capsys)
    assert not out.exists()


def test_replay_report_and_export_refuse_an_output_in_a_missing_folder(
        no_work: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = tmp_path / "rec"  # never read: the output is refused first
    for cmd, option, name in (("replay", "--out", "x.rrd"), ("report", "--out", "x.png"), ("export", "--csv", "x.csv")):
        target = tmp_path / "nodir" / name
        _refused([cmd, str(rec), option, str(target)], f"{option} {target}: folder {target.parent} does not exist",
                 capsys)
    _refused(["export", str(rec), "--csv", str(tmp_path)], f"--csv {tmp_path}: is a folder; give a file name", capsys)


def test_an_output_folder_that_is_not_writable_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Tried by making a probe folder in it (root passes ``os.access`` everywhere: the probe is refused as it
    would be for another user)."""
    import tempfile

    from exort.commands import preflight
    from exort.commands.preflight import check_output_dir

    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    real_mkdtemp = tempfile.mkdtemp

    def mkdtemp(prefix: str, dir: Path) -> str:
        if Path(dir) == locked:
            raise PermissionError(13, "Permission denied")
        return real_mkdtemp(prefix=prefix, dir=dir)

    monkeypatch.setattr(preflight.tempfile, "mkdtemp", mkdtemp)
    with pytest.raises(ConfigError, match=f"^--out {locked / 'rec'}: folder {locked} does not take new files "
                                          r"\(Permission denied\)$"):
        check_output_dir("--out", locked / "rec")
    assert list(locked.iterdir()) == []


# ---- the safety config's stop section -----------------------------------------------------------------
def _safety(tmp_path: Path, line: str) -> Path:
    from exort.paths import CONFIG_DIR

    text = (CONFIG_DIR / "safety" / "default.yaml").read_text()
    start = text.index("\nstop:\n") + len("\nstop:\n")
    key = line.split(":")[0].strip()
    lines = text[start:].splitlines(keepends=True)
    i = next(i for i, x in enumerate(lines) if x.strip().startswith(f"{key}:"))
    lines[i] = f"  {line}\n"
    path = tmp_path / "safety.yaml"
    path.write_text(text[:start] + "".join(lines))
    return path


@pytest.mark.parametrize(("line", "message"), [
    ("max_acceleration: [10, 10, 10]", "stop.max_acceleration: expected 1 or 5 numbers, got 3"),
    ("max_jerk: []", "stop.max_jerk: expected 1 or 5 numbers, got 0"),
    ("max_acceleration: [10, 10, fast, 10, 10]", "stop.max_acceleration[2]: expected a number, got str 'fast'"),
    ("max_acceleration: [10, 10, 10, true, 10]", "stop.max_acceleration[3]: expected a number, got bool True"),
    ("max_jerk: [200, 200, 200, 200, -1]", "stop.max_jerk[4]: must be finite and > 0, got -1.0"),
    ("max_acceleration: 0", "stop.max_acceleration: must be finite and > 0, got 0.0"),
    ("stop_time: 0", "stop.stop_time: value 0.0 is outside [0.001, 5.0]"),
])
def test_stop_section_errors_are_one_line_naming_file_key_and_value(
        line: str, message: str, tmp_path: Path, robot: RobotModel) -> None:
    from exort.assembly.safety_config import build_supervisor, load_safety

    path = _safety(tmp_path, line)
    with pytest.raises(ConfigError) as exc:
        build_supervisor(load_safety(path), robot, 1e-3)
    assert str(exc.value) == f"{path}: {message}"


def test_a_one_entry_stop_list_applies_to_every_joint(tmp_path: Path, robot: RobotModel) -> None:
    from exort.assembly.safety_config import build_supervisor, load_safety

    supervisor = build_supervisor(load_safety(_safety(tmp_path, "max_acceleration: [12]")), robot, 1e-3)
    assert supervisor.stop_law.max_acceleration.tolist() == [12.0] * robot.n


def test_assemble_refuses_unknown_configs_fractions_and_a_negative_encoder_step(tmp_path: Path) -> None:
    """Config names list the shipped ones; a count is never truncated; the simulator's deploy config is
    checked key by key (a negative encoder step would trip a misleading stale state)."""
    from exort.assembly.build import assemble
    from exort.paths import CONFIG_DIR

    with pytest.raises(ConfigError, match=r"nosuch: no such safety config; shipped safety: default"):
        assemble(fast=True, safety="nosuch")
    with pytest.raises(ConfigError, match=r"nosuch: no such deploy config; shipped deploy: .*\bsim\b"):
        assemble(fast=True, deploy="nosuch")
    safety = tmp_path / "safety.yaml"
    default_safety = (CONFIG_DIR / "safety" / "default.yaml").read_text()
    safety.write_text(default_safety.replace("stale_cycles: 3 ", "stale_cycles: 2.5 "))
    with pytest.raises(ConfigError, match=r"monitors\.stale_cycles: expected an integer, got float 2\.5"):
        assemble(fast=True, safety=str(safety))
    sim = (CONFIG_DIR / "deploy" / "sim.yaml").read_text()
    assert "encoder_resolution:" in sim
    deploy = tmp_path / "sim.yaml"
    deploy.write_text("\n".join("  encoder_resolution: -0.001" if "encoder_resolution:" in line else line
                                for line in sim.splitlines()))
    with pytest.raises(ConfigError, match=r"plant\.encoder_resolution: -0\.001 rad must be > 0"):
        assemble(fast=True, deploy=str(deploy))


def test_an_empty_session_name_and_a_file_given_as_a_session_folder_are_named(
        robot: RobotModel, tmp_path: Path) -> None:
    from exort.records.replay import read_recorded_session
    from exort.trajectory.patient import load_patient
    from exort.trajectory.session import load_session as load_therapy_session

    with pytest.raises(ConfigError, match=r"^'': no such session file; shipped sessions: "):
        load_therapy_session("", load_patient("default", robot))
    a_file = tmp_path / "notes.txt"
    a_file.write_text("")
    with pytest.raises(ConfigError, match=rf"session folder {a_file} is a file, not a session folder"):
        read_recorded_session(a_file)


def test_an_empty_name_inside_a_controller_list_and_an_unknown_interface_are_refused(
        no_work: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _refused(["compare", "paper_s1", "--controllers", "pd_gravity,,smc", "--out", str(tmp_path / "o")],
             "--controllers 'pd_gravity,,smc': name 2 of the list is empty", capsys)
    _refused(["emulate", "exo5_virtual", "--interface", "bogusbus"],
             "--interface 'bogusbus': not a python-can interface; one of socketcan, virtual, pcan, kvaser, slcan, "
             "ixxat, vector, gs_usb", capsys)


def test_an_encoder_too_coarse_for_the_frozen_sensor_check_is_refused(tmp_path: Path) -> None:
    """A 1 rad encoder step would stop the session with a misleading stale state: at 1 kHz the default
    frozen-sensor check (3 repeats, 0.05 rad/s) tolerates at most 1.5e-4 rad."""
    from exort.assembly.build import assemble
    from exort.paths import CONFIG_DIR

    sim = (CONFIG_DIR / "deploy" / "sim.yaml").read_text()
    deploy = tmp_path / "sim.yaml"

    def with_encoder(step: str) -> str:
        deploy.write_text("\n".join(f"  encoder_resolution: {step}" if "encoder_resolution:" in line else line
                                    for line in sim.splitlines()))
        return str(deploy)

    with pytest.raises(ConfigError, match=(
            r"sim\.yaml: plant\.encoder_resolution: shoulder_flexion: a position quantum of 1 rad is coarser than "
            r"the frozen-sensor monitor of .*default\.yaml allows at 1000 Hz \(3 repeats × 0\.05 rad/s × 1 ms = "
            r"0\.00015 rad\).* set monitors\.stale_cycles >= 20000 or monitors\.frozen_velocity >= 333 rad/s")):
        assemble(fast=True, deploy=with_encoder("1.0"))
    run = assemble(fast=True, deploy=with_encoder("1.5e-4"))  # exactly at the limit: accepted
    run.loop.joints.shutdown()
