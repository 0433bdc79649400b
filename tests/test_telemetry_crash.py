"""A killed ``exort run`` (SIGKILL, no clean-up at all) still leaves a readable telemetry.rrd: the
writer process sees its pipe close and flushes what it had."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from test_telemetry_rrd import row_counts


def test_killed_run_leaves_a_readable_rrd(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "exort", "run", "--fast", "--quiet", "--session", "elbow_forearm", "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    rrd = out / "telemetry.rrd"
    try:
        deadline = time.monotonic() + 120.0
        while not (rrd.exists() and rrd.stat().st_size > 2_000_000):  # a few seconds of data
            assert proc.poll() is None, "exort run ended before it could be killed"
            assert time.monotonic() < deadline, "no telemetry arrived"
            time.sleep(0.2)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    # the orphaned writer process flushes and exits: wait until the file stops changing
    size, deadline = -1, time.monotonic() + 30.0
    while rrd.stat().st_size != size and time.monotonic() < deadline:
        size = rrd.stat().st_size
        time.sleep(1.0)
    counts = row_counts(rrd)
    position = counts["/joints/elbow_flexion/position"]
    assert position > 1000
    for j in ("shoulder_flexion", "forearm_pronation"):
        assert counts[f"/joints/{j}/position"] == position  # whole blocks only: every group alike
