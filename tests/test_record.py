"""The session record: complete and faithful after a normal run, readable after a killed ``exort run``,
and a failing writer thread is reported, not silent."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from exort.paths import ROOT
from exort.record import SessionRecord, read_record
from exort.telemetry.ring import Ring, SampleLayout


def small_ring() -> Ring:
    return Ring(SampleLayout([("cycle", 1, "", False), ("x", 2, "rad", False)]), capacity=4096)


def push(ring: Ring, start: int, count: int) -> None:
    row = ring.layout.row()
    for k in range(start, start + count):
        row[:] = (k, np.sin(k), 1.0 / (k + 1))
        ring.push(row)


def test_a_closed_record_holds_every_row_to_eight_digits(tmp_path: Path) -> None:
    ring = small_ring()
    rec = SessionRecord(ring, tmp_path / "rec", flush_s=0.05)
    rec.start({"session": "unit"})
    push(ring, 0, 3000)
    time.sleep(0.1)
    push(ring, 3000, 2000)
    rec.close()
    rec.write_summary({"outcome": "completed"})
    header, table = read_record(rec.csv_path)
    assert header == ["cycle", "x[0]", "x[1]"]
    assert table.shape == (5000, 3) and rec.dropped == 0 and rec.rows == 5000
    k = np.arange(5000)
    assert np.array_equal(table[:, 0], k)
    np.testing.assert_allclose(table[:, 1], np.sin(k), rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(table[:, 2], 1.0 / (k + 1), rtol=1e-7)
    meta = json.loads(rec.meta_path.read_text())
    assert meta["session"] == "unit" and meta["columns"] == header and meta["units"]["x"] == "rad"
    assert json.loads(rec.summary_path.read_text())["record_rows"] == 5000


def test_read_record_ignores_a_line_cut_by_a_kill(tmp_path: Path) -> None:
    p = tmp_path / "cycles.csv"
    p.write_text("cycle,x\n0,1.5\n1,2.5\n2,3.")
    header, table = read_record(p)
    assert header == ["cycle", "x"] and table.tolist() == [[0, 1.5], [1, 2.5]]


class BrokenFile:
    closed = False

    def write(self, text: str) -> int:
        raise OSError(28, "No space left on device")

    def flush(self) -> None: ...

    def close(self) -> None:
        self.closed = True


def test_a_failing_writer_stores_its_exception(tmp_path: Path) -> None:
    ring = small_ring()
    rec = SessionRecord(ring, tmp_path / "rec")
    rec.start({})
    rec._file.close()
    rec._file = BrokenFile()
    push(ring, 0, 10)
    deadline = time.monotonic() + 5.0
    while rec.error is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert isinstance(rec.error, OSError) and "No space left" in str(rec.error)
    rec.close()  # returns; does not retry the broken file


def test_a_killed_exort_run_leaves_a_readable_record(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    cmd = [sys.executable, "-m", "exort", "run", "--fast", "--quiet", "--session", "elbow_forearm",
           "--controller", "computed_torque", "--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    csv = out / "cycles.csv"
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and (not csv.exists() or csv.stat().st_size < 2_000_000):
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            time.sleep(0.05)
        time.sleep(1.2)  # at least one more flush
        assert proc.poll() is None, "the run finished before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "summary.json").exists()  # it really died mid-run
    meta = json.loads((out / "meta.json").read_text())
    header, table = read_record(csv)
    assert header == meta["columns"]
    assert len(table) > 1000
    cycles = table[:, header.index("cycle")]
    assert cycles[0] == 0 and np.all(np.diff(cycles) >= 1)  # in order (a gap would be counted drops)
    t = table[:, header.index("t")]
    np.testing.assert_allclose(t, cycles * 1e-3, atol=1e-6)
    q = table[:, [i for i, h in enumerate(header) if h.startswith("q.")]]
    assert np.isfinite(q).all() and q.shape[1] == 5
