"""The gRPC sinks end to end, without a display: ``connect`` and ``spawn`` really deliver the rows.

The receiving end is Rerun's own server (the ``rerun`` binary of the wheel, ``--save``: it writes everything it
receives into an .rrd), on a free port of 127.0.0.1. ``connect`` goes through the live writer's process as in
``exort run``. ``spawn`` runs a stand-in "viewer" executable that records its command line and then runs that
server with it, so the test sees what exort starts (arguments, bind address) and that data reaches it. What
is not tested: that a real viewer window opens (it needs a display and a GPU).
"""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import pytest
import rerun as rr
import rerun_cli
from telemetry_samples import layout, push_rows, rows
from test_telemetry_rrd import row_counts
from test_telemetry_sinks import free_port, listening

from exort.telemetry import sinks
from exort.telemetry.entities import plan_groups
from exort.telemetry.live_writer import LiveSpec, RerunWriter
from exort.telemetry.ring import Ring
from exort.telemetry.sinks import SinkSpec, open_recording

RERUN = Path(rerun_cli.__file__).parent / "rerun"  # the binary itself (.venv/bin/rerun is a wrapper around it)
START_S = 30.0  # the server listens within a second; allow for a loaded machine


def wait_until(check: object, what: str, timeout_s: float = START_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not check():  # type: ignore[operator]
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def stop(pid: int) -> None:
    """End the spawned "viewer" and wait for it (the server writes what it receives as it comes, so nothing
    is lost; it has no graceful stop: SIGINT and SIGTERM both end it at once)."""
    os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + START_S
    while time.monotonic() < deadline:
        try:
            os.waitpid(pid, os.WNOHANG)
            os.kill(pid, 0)
        except (ProcessLookupError, ChildProcessError):
            return
        time.sleep(0.05)
    os.kill(pid, signal.SIGKILL)


def counts_once_received(path: Path, expected: dict[str, int]) -> dict[str, int]:
    """Row counts of the server's .rrd once it has at least ``expected`` rows on those entities."""
    counts: dict[str, int] = {}

    def arrived() -> bool:
        nonlocal counts
        try:
            counts = row_counts(path)
        except Exception:  # not written yet, or a chunk half written
            return False
        return all(counts.get(e, 0) >= n for e, n in expected.items())

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a file still being written has no footer yet
        wait_until(arrived, f"{expected} in {path.name}")
    return counts


@pytest.fixture
def server(tmp_path: Path) -> Iterator[tuple[int, Path]]:
    """Rerun's gRPC server on 127.0.0.1:<free port>, saving what it receives to ``received.rrd``."""
    port, out = free_port(), tmp_path / "received.rrd"
    with subprocess.Popen([str(RERUN), "--bind", "127.0.0.1", "--port", str(port), "--save", str(out)],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) as proc:
        try:
            wait_until(lambda: listening(port) or proc.poll() is not None, "the rerun server")
            assert proc.poll() is None, "the rerun server exited at start"
            yield port, out
        finally:
            proc.terminate()
            proc.wait(START_S)


def test_connect_delivers_every_row_to_a_grpc_server(server: tuple[int, Path]) -> None:
    port, out = server
    lay = layout()
    ring = Ring(lay, 4096)
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    writer = RerunWriter(ring, LiveSpec(lay, [SinkSpec("connect", url)], "grpc-test"), rate_hz=20)
    writer.start()
    cycles = 1234
    for start in range(0, cycles, 400):
        push_rows(ring, rows(lay, start, min(400, cycles - start)))
        time.sleep(0.05)  # the writer drains while the "loop" runs
    writer.close()  # flushes: returns once the sink has the data
    assert writer.error is None and writer.summary()["rows"] == cycles and writer.summary()["dropped"] == 0
    groups = [f"/{g.entity}" for g in plan_groups(lay)]
    counts = counts_once_received(out, dict.fromkeys(groups, cycles))
    for g in groups:
        assert counts[g] == cycles, g


def test_spawn_starts_the_viewer_on_loopback_and_streams_to_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    port, out, args, pidfile = free_port(), tmp_path / "received.rrd", tmp_path / "args", tmp_path / "pid"
    viewer = tmp_path / "viewer"  # stands in for the viewer: records its arguments, then runs the server with them
    viewer.write_text(f'#!/bin/sh\necho $$ > "{pidfile}"\nprintf "%s\\n" "$@" > "{args}"\n'
                      f'exec "{RERUN}" "$@" --save "{out}"\n')
    viewer.chmod(viewer.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setattr(sinks, "viewer_executable", lambda: str(viewer))
    monkeypatch.setenv("DISPLAY", ":99")
    rec = open_recording([SinkSpec("spawn")], blueprint=None, recording_id="spawn-test", viewer_port=port)
    assert rec is not None
    pid = int(pidfile.read_text())
    try:
        argv = args.read_text().split()
        assert argv[:4] == ["--bind", "127.0.0.1", "--port", str(port)]  # never Rerun's default 0.0.0.0
        assert listening(port) == ["0100007F"]
        rec.send_columns("signal", indexes=[rr.TimeColumn("time", duration=[0.0, 0.001, 0.002])],
                         columns=rr.Scalars.columns(scalars=[1.0, 2.0, 3.0]))
        rec.flush()
        rec.disconnect()
        assert counts_once_received(out, {"/signal": 3})["/signal"] == 3
        # a viewer that is already listening is reused, not started twice
        calls: list[list[str]] = []
        monkeypatch.setattr(sinks.subprocess, "Popen", lambda cmd, **kw: calls.append(cmd))
        assert sinks.spawn_viewer(str(viewer), port) == f"rerun+http://127.0.0.1:{port}/proxy" and calls == []
    finally:
        stop(pid)


def test_spawn_reports_a_viewer_that_exits(tmp_path: Path) -> None:
    broken = tmp_path / "viewer"
    broken.write_text("#!/bin/sh\nexit 3\n")
    broken.chmod(broken.stat().st_mode | stat.S_IXUSR)
    with pytest.raises(sinks.ConfigError, match="exited with code 3"):
        sinks.spawn_viewer(str(broken), free_port())
