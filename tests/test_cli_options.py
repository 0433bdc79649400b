"""``exort run`` checks every option before anything starts: no record folder, no shared memory, no child.

The build (``assemble``) is replaced by a function that fails the test, so each refusal is shown to come
before any work; the refusal is one line ``exort run: error: ...`` and exit status 2. The free-space check
runs inside ``assemble`` before the loop (and its ring) exists, with an injected free-space figure.
"""

from __future__ import annotations

import os
import re
import socket
from pathlib import Path
from typing import Any

import pytest

from exort.cli import main

RUN = ["run", "--fast", "--quiet"]


def _no_work(*_args: Any, **_kwargs: Any) -> Any:
    raise AssertionError("work started before the bad option was refused")


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    import exort.commands.run

    monkeypatch.setattr(exort.commands.run, "assemble", _no_work)


def _error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("exort run: error: ") and err.count("\n") == 1, err
    return err.removeprefix("exort run: error: ").rstrip("\n")


@pytest.mark.parametrize(("args", "message"), [
    (["--rerun", "serve", "0"], "--rerun serve 0: the port must be a number from 1 to 65535"),
    (["--rerun", "serve", "99999"], "--rerun serve 99999: the port must be a number from 1 to 65535"),
    (["--rerun", "save", "x.txt"], "--rerun save x.txt: the file name must end in .rrd"),
    (["--rerun-bind", "999.1.1.1"], "--rerun-bind '999.1.1.1': not an IP address (e.g. 127.0.0.1, 0.0.0.0 or ::1)"),
    (["--rerun-bind", "localhost"], "--rerun-bind 'localhost': not an IP address (e.g. 127.0.0.1, 0.0.0.0 or ::1)"),
    (["--rerun", "serve", "--rerun-bind", "192.0.2.1"], "--rerun serve: cannot listen on 192.0.2.1:9876 "
                                                        "(Cannot assign requested address)"),
    (["--hold", "1e9"], "--hold 1e+09: must be in [0, 60]"),
    (["--out", "/proc/x"], "--out /proc/x: folder /proc does not take new files (No such file or directory)"),
    (["--json", "/proc/x.json"], "--json /proc/x.json: folder /proc does not take new files "
                                  "(No such file or directory)"),
    (["--rerun", "save", "/proc/t.rrd"], "--rerun save /proc/t.rrd: folder /proc does not take new files "
                                          "(No such file or directory)"),
], ids=lambda v: " ".join(v) if isinstance(v, list) else "")
def test_a_bad_option_is_refused_before_any_work(args: list[str], message: str, no_work: None, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str],
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert _error([*RUN, *args], capsys) == message
    assert list(tmp_path.iterdir()) == []  # no record folder, no probe left behind


def test_a_serve_port_in_use_is_refused(no_work: None, capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        message = _error([*RUN, "--rerun", "serve", str(port)], capsys)
    assert message == f"--rerun serve {port}: cannot listen on 127.0.0.1:{port} (Address already in use)"


def test_spawn_without_a_display_is_refused_before_any_work(no_work: None, capsys: pytest.CaptureFixture[str],
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert _error([*RUN, "--rerun", "spawn"], capsys).startswith("--rerun spawn: no display or no rerun viewer here")


def test_a_record_the_disk_cannot_hold_is_refused_before_the_loop_exists(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """With 1 MiB free, the default session's record (~80 s at 1 kHz, 776 bytes a row: ~103 MiB) is refused,
    naming what it needs; no ring segment appears in /dev/shm and no record folder is made."""
    import exort.assembly.record_budget as budget
    import exort.loop.control_loop

    monkeypatch.setattr(budget, "free_space", lambda folder: 1 << 20)
    monkeypatch.setattr(exort.loop.control_loop, "ControlLoop", _no_work)
    from exort.telemetry.segments import prefix

    own = f"{prefix()}-{os.getpid()}-"  # an earlier in-process run of this process may have left its own
    before = {name for name in os.listdir("/dev/shm") if name.startswith(own)}
    message = _error([*RUN, "--rerun", "off", "--out", str(tmp_path / "rec")], capsys)
    assert re.fullmatch(rf"record {re.escape(str(tmp_path / 'rec'))}: the session \(\d+ s at 1000 Hz, 776 bytes a "
                        r"cycle\) needs \d+(\.\d+)? MiB of disk, but only 1 MiB is free there", message), message
    assert {name for name in os.listdir("/dev/shm") if name.startswith(own)} == before
    assert list(tmp_path.iterdir()) == []


def test_record_bytes_grow_with_duration_and_rate() -> None:
    from exort.assembly.record_budget import FIXED_BYTES, MARGIN_S, record_bytes, row_bytes
    from exort.model import load_robot

    joints = load_robot().joint_names
    row = row_bytes(joints)
    assert row % 8 == 0 and row > 8 * 14 * len(joints)  # float64 columns: at least the 14 per-joint channels
    assert record_bytes(100.0, 1000.0, joints) == round((100.0 + MARGIN_S) * 1000.0) * row + FIXED_BYTES
    assert record_bytes(200.0, 1000.0, joints) - record_bytes(100.0, 1000.0, joints) == 100_000 * row
    assert record_bytes(1e9, 1000.0, joints) > 600 * 2**40  # the duration: 1e9 s, hundreds of TiB


@pytest.mark.parametrize(("argv", "message"), [
    (["sweep", "paper_s1", "--samples", "1000000"], "--samples 1000000: must be in [1, 100000]"),
    (["sweep", "paper_s1", "--workers", "5000"], "--workers 5000: must be in [1, 1024]"),
    (["tune", "paper_s1", "--controller", "smc", "--generations", "100000"],
     "--generations 100000: must be in [1, 1000]"),
    (["tune", "paper_s1", "--controller", "smc", "--population", "100000"],
     "--population 100000: must be in [5, 1000]"),
    (["ctl", "status", "--timeout", "1e9"], "--timeout 1e+09: must be in [0.001, 600]"),
    (["ctl", "status", "--timeout", "0"], "--timeout 0: must be in [0.001, 600]"),
    (["emulate", "exo5_virtual", "--duration", "1e12"], "--duration 1e+12: must be in [0, 604800]"),
    (["emulate", "exo5_virtual", "--duration", "inf"], "--duration inf: must be finite and in [0, 604800]"),
], ids=lambda v: " ".join(v) if isinstance(v, list) else "")
def test_every_count_and_duration_of_the_other_commands_has_an_upper_bound(
        argv: list[str], message: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    import exort.research.sweep
    import exort.research.tuning

    monkeypatch.setattr(exort.research.sweep, "run_sweep", _no_work)
    monkeypatch.setattr(exort.research.tuning, "tune", _no_work)
    assert main(argv) == 2
    assert capsys.readouterr().err == f"exort {argv[0]}: error: {message}\n"


@pytest.mark.parametrize(("key", "value"), [("duration", 1e9), ("rate_hz", 1e7), ("plant_rate_hz", 1e9)])
def test_a_scenario_beyond_its_bounds_is_refused(key: str, value: float, tmp_path: Path) -> None:
    import yaml

    from exort.paths import CONFIG_DIR
    from exort.research.scenario import load_scenario
    from hal.errors import ConfigError

    data = yaml.safe_load((CONFIG_DIR / "scenarios" / "paper_s1.yaml").read_text())
    data[key] = value
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))}: {key}: .*is outside \["):
        load_scenario(path)
