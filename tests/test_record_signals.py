"""Whatever ends ``exort run`` (SIGKILL of its process or of its whole process group, SIGTERM or SIGHUP to
the group: systemd, a closed terminal), the record holds every row the loop produced, the .rrd is
readable with the same rows, every writer process ends and the shared-memory segment is freed. A parent
that exits without closing its writers (an exception) neither hangs nor loses rows.

Each test waits for events (a row count, processes ending), never for a time; the bound on each wait
only keeps a broken build from hanging the suite.
"""

from __future__ import annotations

import json
import mmap
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from test_cli_validation import SHORT_SESSION
from test_telemetry_rrd import row_counts

from exort.records.record import read_record
from exort.telemetry.segments import SHM_DIR, owner_of, segments
from exort.telemetry.sinks import DEFAULT_RERUN_RATE_HZ

BOUND_S = 300.0  # only against a hang: every wait ends on an event long before

LONG_SESSION = SHORT_SESSION.replace("repetitions: 1\n", "repetitions: 40\n")  # about 80 s of session


def wait_until(done: Callable[[], bool], what: str) -> None:
    deadline = time.monotonic() + BOUND_S
    while not done():
        assert time.monotonic() < deadline, f"never happened: {what}"
        time.sleep(0.02)


def children_of(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{entry}/stat") as f:
                if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(entry))
        except (FileNotFoundError, ProcessLookupError):
            continue
    return out


def ended(pid: int) -> bool:
    """The process is gone or a zombie (an orphan's reaper may be slow)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except (FileNotFoundError, ProcessLookupError):
        return True


def rows_pushed(segment: mmap.mmap) -> int:
    """The ring's ``written`` counter (its header's second int64)."""
    return int(np.frombuffer(segment, dtype=np.int64, count=2)[1])


@pytest.mark.parametrize(("whom", "signum"), [
    ("process", signal.SIGKILL), ("group", signal.SIGKILL), ("group", signal.SIGTERM), ("group", signal.SIGHUP),
])
def test_a_signalled_run_loses_no_row_and_frees_its_segment(tmp_path: Path, whom: str, signum: int) -> None:
    session, out = tmp_path / "long.yaml", tmp_path / "rec"
    session.write_text(LONG_SESSION)
    proc = subprocess.Popen(
        [sys.executable, "-m", "exort", "run", "--fast", "--quiet", "--session", str(session), "--out", str(out)],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        table = out / "cycles.f64"
        wait_until(lambda: proc.poll() is not None or (table.exists() and table.stat().st_size > 2_000_000),
                   "2 MB of rows")
        assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
        (name,) = [n for n in segments() if owner_of(n) == proc.pid]
        with open(os.path.join(SHM_DIR, name), "rb") as f:
            ring = mmap.mmap(f.fileno(), 0, prot=mmap.PROT_READ)
        writers = children_of(proc.pid)
        (os.killpg if whom == "group" else os.kill)(proc.pid, signum)
        proc.wait(BOUND_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    wait_until(lambda: all(ended(p) for p in writers), "the writer processes end")
    pushed = rows_pushed(ring)
    ring.close()
    labels, rows = read_record(out)
    assert rows.shape[0] == pushed > 1000
    assert rows[:, labels.index("cycle")].tolist() == list(range(pushed))
    t = rows[:, labels.index("t")]  # the .rrd plots the first row of each slot at the default rate
    plotted = np.unique(np.floor(t * DEFAULT_RERUN_RATE_HZ + 1e-9)).size
    assert row_counts(out / "telemetry.rrd")["/joints/elbow_flexion/position"] == plotted
    assert name not in segments()
    if signum == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL and not (out / "summary.json").exists()
    else:  # an operator stop: the session ends under control and says why
        summary = json.loads((out / "summary.json").read_text())
        assert proc.returncode == 0, proc.stderr.read().decode() if proc.stderr else ""
        assert summary["outcome"] == f"stopped: operator stop ({signal.Signals(signum).name})"
        assert summary["record_rows"] == pushed and summary["record_dropped"] == 0


PARENT_FAILS = """\
import sys
from exort.records.record import RecordWriter
from exort.telemetry.ring import Ring, SampleLayout

if __name__ == "__main__":
    ring = Ring(SampleLayout([("cycle", 1, "", False)]), 4096)
    rec = RecordWriter(ring, sys.argv[1])
    rec.start({})
    row = ring.layout.row()
    for k in range(3000):
        row[0] = k
        ring.push(row)
    raise RuntimeError("the session failed")  # rec.close() is never called
"""


def test_a_parent_that_fails_without_closing_its_writer_exits_with_every_row(tmp_path: Path) -> None:
    script = tmp_path / "fails.py"
    script.write_text(PARENT_FAILS)
    before = set(segments())
    proc = subprocess.run([sys.executable, str(script), str(tmp_path / "rec")], capture_output=True, text=True,
                          timeout=BOUND_S)
    assert proc.returncode == 1 and "RuntimeError: the session failed" in proc.stderr
    assert read_record(tmp_path / "rec")[1][:, 0].tolist() == list(range(3000))
    assert set(segments()) == before


def test_a_new_ring_removes_the_segments_of_dead_sessions_only(capsys: pytest.CaptureFixture[str]) -> None:
    from exort.telemetry.ring import Ring, SampleLayout
    from exort.telemetry.segments import prefix

    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead, alive = int(gone.stdout), os.getppid()  # a pid that has ended; one that runs (pytest's parent)
    names = {pid: f"{prefix()}-{pid}-{os.urandom(6).hex()}" for pid in (dead, alive)}
    for name in names.values():
        with open(os.path.join(SHM_DIR, name), "wb") as f:
            f.truncate(1 << 20)
    try:
        ring = Ring(SampleLayout([("cycle", 1, "", False)]), 8)
        assert names[dead] not in segments() and names[alive] in segments()
        err = capsys.readouterr().err.strip()
        assert err == (f"exort: removed {SHM_DIR}/{names[dead]} (1.0 MiB), the telemetry ring of a session "
                       f"whose process {dead} ended without freeing it")
        del ring
    finally:
        for name in names.values():
            if name in segments():
                os.unlink(os.path.join(SHM_DIR, name))


CHILD_STUCK = """\
import time
from exort.telemetry.child import ChildDrain
from exort.telemetry.ring import Ring, SampleLayout


class Stuck:
    def consume(self, rows, dropped):
        time.sleep(3600)  # a sink that never returns

    def finish(self):
        return {}


def stuck(layout):
    return Stuck()


if __name__ == "__main__":
    ring = Ring(SampleLayout([("cycle", 1, "", False)]), 64)
    child = ChildDrain(ring, "stuck", stuck, orphan_s=1)
    child.start()
    ring.push(ring.layout.row())
    print(child.pid, flush=True)
    time.sleep(3600)
"""


def test_an_orphaned_child_stuck_in_its_sink_still_ends(tmp_path: Path) -> None:
    script = tmp_path / "stuck.py"
    script.write_text(CHILD_STUCK)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        child = int(proc.stdout.readline())  # the child is up, and has a row to get stuck on
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    wait_until(lambda: ended(child), "the orphan ends")
