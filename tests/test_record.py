"""The session record: complete and bit-exact after a normal run, readable after a killed ``exort run``
(a torn last row is dropped), a failing or dead writer process is reported, not silent, and ``exort export``
writes the same table as CSV."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import resource
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from exort.records.record import RecordWriter, read_record
from exort.telemetry.ring import Ring, SampleLayout


def small_ring() -> Ring:
    return Ring(SampleLayout([("cycle", 1, "", False), ("x", 2, "rad", False)]), capacity=4096)


def push(ring: Ring, start: int, count: int) -> None:
    row = ring.layout.row()
    for k in range(start, start + count):
        row[:] = (k, np.sin(k), 1.0 / (k + 1))
        ring.push(row)


def test_a_closed_record_holds_every_row_exactly(tmp_path: Path) -> None:
    ring = small_ring()
    rec = RecordWriter(ring, tmp_path / "rec", flush_s=0.05)
    rec.start({"session": "unit"})
    push(ring, 0, 3000)
    time.sleep(0.1)
    push(ring, 3000, 2000)
    rec.close()
    rec.write_summary({"outcome": "completed"})
    header, table = read_record(rec.directory)
    assert header == ["cycle", "x[0]", "x[1]"]
    assert table.shape == (5000, 3) and rec.dropped == 0 and rec.rows == 5000
    assert rec.table_path.stat().st_size == 5000 * 3 * 8  # raw float64 rows, no header
    k = np.arange(5000)
    assert np.array_equal(table[:, 0], k)
    assert np.array_equal(table[:, 1], np.sin(k)) and np.array_equal(table[:, 2], 1.0 / (k + 1))
    meta = json.loads(rec.meta_path.read_text())
    assert meta["session"] == "unit" and meta["columns"] == header and meta["units"]["x"] == "rad"
    assert meta["table"] == {"file": "cycles.f64", "dtype": "<f8", "row_width": 3}
    assert read_record(rec.table_path)[1].tobytes() == table.tobytes()  # the file or its directory
    assert json.loads(rec.summary_path.read_text())["record_rows"] == 5000


def test_read_record_ignores_a_row_cut_by_a_kill(tmp_path: Path) -> None:
    (tmp_path / "meta.json").write_text(json.dumps({"columns": ["cycle", "x"]}))
    rows = np.array([[0, 1.5], [1, 2.5], [2, 3.5]], dtype="<f8").tobytes()
    for cut, expected in ((len(rows) - 3, 2), (len(rows) - 8, 2), (len(rows) - 16, 2), (0, 0), (len(rows), 3)):
        (tmp_path / "cycles.f64").write_bytes(rows[:cut])
        header, table = read_record(tmp_path)
        assert header == ["cycle", "x"] and table.shape == (expected, 2), cut
        assert table.tolist() == [[0, 1.5], [1, 2.5], [2, 3.5]][:expected]


def test_a_corrupt_or_missing_meta_json_is_named(tmp_path: Path) -> None:
    from exort.records.replay import read_recorded_session
    from hal.errors import ConfigError

    (tmp_path / "cycles.f64").write_bytes(np.zeros(4, dtype="<f8").tobytes())
    (tmp_path / "meta.json").write_text('{"columns": ["cycle", "x"')  # cut by a crash
    with pytest.raises(ConfigError, match=r"meta\.json is not valid JSON"):
        read_recorded_session(tmp_path)
    (tmp_path / "meta.json").unlink()
    with pytest.raises(ConfigError, match=r"meta\.json"):
        read_recorded_session(tmp_path)


def test_export_writes_the_table_as_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from exort.cli import main

    ring = Ring(SampleLayout([("cycle", 1, "", False), ("q", 2, "rad", True)], ["a", "b"]), capacity=64)
    rec = RecordWriter(ring, tmp_path / "rec")
    rec.start({})
    row = ring.layout.row()
    for k in range(10):
        row[:] = (k, np.sin(k) * 1e-9, np.pi * k)
        ring.push(row)
    rec.close()
    assert main(["export", str(tmp_path / "rec"), "--csv", str(tmp_path / "t.csv")]) == 0
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines[0] == "cycle,q.a,q.b" and len(lines) == 11
    back = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    assert np.array_equal(back, read_record(tmp_path / "rec")[1])  # %.17g: every float64 exactly
    assert "10 rows" in capsys.readouterr().out
    assert main(["export", str(tmp_path / "rec")]) == 0 and (tmp_path / "rec" / "cycles.csv").is_file()
    assert main(["export", str(tmp_path / "nothing")]) == 2


def test_a_dead_writer_process_is_an_error(tmp_path: Path) -> None:
    """The writer runs in a child process: its death (OOM killer, a crash) must reach the loop as ``error``."""
    ring = small_ring()
    rec = RecordWriter(ring, tmp_path / "rec")
    rec.start({})
    assert rec.error is None and rec.pid is not None and rec.pid != os.getpid()
    assert os.sched_getscheduler(rec.pid) == os.SCHED_OTHER  # not SCHED_IDLE: the record must not starve
    push(ring, 0, 10)
    os.kill(rec.pid, signal.SIGKILL)
    deadline = time.monotonic() + 5.0
    while rec.error is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.error is not None and "died" in str(rec.error)
    rec.close()  # returns


def test_a_record_that_cannot_be_created_fails_at_start(tmp_path: Path) -> None:
    (tmp_path / "a_file").write_text("")
    rec = RecordWriter(small_ring(), tmp_path / "a_file" / "rec")  # its parent is a file
    with pytest.raises(NotADirectoryError):
        rec.start({})
    rec.close()


@contextlib.contextmanager
def file_size_limit(limit: int) -> Iterator[None]:
    """Files written by processes started inside get at most ``limit`` bytes; a longer write fails with
    EFBIG, as one on a full disk fails with ENOSPC (Python ignores SIGXFSZ)."""
    previous = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, previous[1]))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, previous)


@pytest.mark.parametrize("writer_failed_first", [False, True])
def test_a_failed_write_is_stored_not_raised_by_close(tmp_path: Path, writer_failed_first: bool) -> None:
    """With a real buffered file a failed write (a full disk) shows at flush time: in the writer (short
    flush period) or only in ``close``'s final flush. Either way ``close`` returns (``exort run`` still
    closes the rest of its telemetry and writes the summary), stores the error and closes the file."""
    ring = small_ring()
    rec = RecordWriter(ring, tmp_path / "rec", flush_s=0.01 if writer_failed_first else 3600.0)
    with file_size_limit(4096):  # the writer process inherits it; meta.json is smaller
        rec.start({})
    push(ring, 0, 1000)  # 24000 bytes
    if writer_failed_first:
        deadline = time.monotonic() + 5.0
        while rec.error is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert rec.error is not None
    rec.close()
    assert isinstance(rec.error, OSError) and rec.error.errno == errno.EFBIG
    assert rec.pid is not None
    with pytest.raises(ProcessLookupError):  # the writer has exited (and was reaped)
        os.kill(rec.pid, 0)
    rec.close()  # idempotent
