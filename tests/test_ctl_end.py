"""``exort ctl end``: a second terminal ends a real-time session as Ctrl-C does (category-2 stop, hold,
exit), where ``exort ctl stop`` only brings the arm to a held rest and waits for ``resume``."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from exort.assembly.build import assemble
from exort.operator_io.control_client import send_command
from exort.operator_io.control_socket import END_CAUSE, ControlServer
from hal.errors import HalError


def test_end_calls_the_session_end_and_is_refused_without_one(tmp_path: Path) -> None:
    run = assemble(fast=True)
    try:
        ended: list[str] = []
        assert ControlServer(run.supervisor, tmp_path / "a.sock").execute("end")["ok"] is False
        reply = ControlServer(run.supervisor, tmp_path / "b.sock", end=ended.append).execute("end")
        assert reply["ok"] is True and ended == [END_CAUSE]
    finally:
        run.loop.joints.shutdown()


def test_ctl_end_ends_a_real_time_session_cleanly(tmp_path: Path) -> None:
    tmp_path.chmod(0o700)
    sock, summary = tmp_path / "ctl.sock", tmp_path / "s.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "exort", "run", "--quiet", "--rerun", "off", "--hold", "0.2", "--socket", str(sock),
         "--json", str(summary), "--out", str(tmp_path / "rec")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            with contextlib.suppress(HalError):  # not yet served (bound, not listening)
                if sock.exists() and send_command("status", sock)["status"]["state"] == "RUNNING":
                    break
            time.sleep(0.2)
        else:
            raise AssertionError("the session never reached RUNNING")
        reply = send_command("end", sock)
        assert reply["ok"] is True, reply
        _out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    s: dict[str, Any] = json.loads(summary.read_text())
    assert s["outcome"] == f"stopped: {END_CAUSE}"
    assert s["safety"]["final_state"] == "SAFE_OFF", s["safety"]
    kinds = [(e["event"], e["after"]) for e in s["safety"]["events"] if e["kind"] == "transition"]
    assert ("stop", "STOPPING") in kinds and ("stopped", "HOLD") in kinds  # a category-2 stop first
    assert not [e for e in s["safety"]["events"] if e["kind"] == "fault"]
    assert not sock.exists()  # the session removed its socket
