"""A writer that falls behind loses the oldest rows, counts them, and never holds up the producer."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
from telemetry_samples import layout, push_rows, rows
from test_telemetry_rrd import row_counts, scalar_column

from exort.telemetry.live_writer import LiveSpec, RerunWriter
from exort.telemetry.ring import Ring
from exort.telemetry.sinks import SinkSpec


def test_overflow_drops_oldest_and_counts(tmp_path: Path) -> None:
    lay = layout()
    ring = Ring(lay, 100)
    path = tmp_path / "overflow.rrd"
    writer = RerunWriter(ring.reader("rerun"), LiveSpec(lay, [SinkSpec("save", str(path))], "overflow"))
    writer.open()  # the child only: the drain thread is not started, we drain by hand, in time then too late
    push_rows(ring, rows(lay, 0, 50))
    writer.thread.drain_once()
    t0 = time.perf_counter()
    push_rows(ring, rows(lay, 50, 250))  # 250 rows into a ring of 100 while the writer is "stuck"
    push_s = time.perf_counter() - t0
    writer.close()  # drains what is left: the newest 100 rows
    summary = writer.summary()
    assert summary["dropped"] == 150 and summary["rows"] == 150
    counts = row_counts(path)
    assert counts["/joints/elbow_flexion/position"] == 150
    t, _ = scalar_column(path, "/joints/elbow_flexion/position")
    expected = np.concatenate((np.arange(0, 50), np.arange(200, 300))) * 1e-3  # the oldest went, in order
    np.testing.assert_allclose(t, expected, atol=1e-9)
    assert counts["/log/state"] == 2  # the first run state and the warning about the dropped rows
    _, timing = scalar_column(path, "/timing/cycle")
    assert np.isnan(timing[50, 0])  # no "period" across the gap
    np.testing.assert_allclose(np.delete(timing[1:, 0], 49), 1000.0, rtol=1e-6)
    assert push_s < 0.1  # the producer never waited for the reader (250 pushes, no sleeping)


def test_ctrl_c_does_not_kill_the_writer_process(tmp_path: Path) -> None:
    """Ctrl-C goes to the whole process group; the loop turns it into a controlled stop, so the writer
    process must outlive it and still flush everything."""
    lay = layout()
    ring = Ring(lay, 1024)
    path = tmp_path / "sigint.rrd"
    writer = RerunWriter(ring.reader("rerun"), LiveSpec(lay, [SinkSpec("save", str(path))], "sigint"))
    writer.open()
    assert writer.pid is not None
    os.kill(writer.pid, signal.SIGINT)
    time.sleep(0.2)
    push_rows(ring, rows(lay, 0, 300))
    writer.thread.drain_once()
    writer.close()
    assert writer.error is None
    assert row_counts(path)["/joints/elbow_flexion/position"] == 300
