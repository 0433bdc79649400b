"""A writer that falls behind loses the oldest rows, counts them, and never holds up the producer."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
from telemetry_samples import layout, push_rows, rows
from test_telemetry_rrd import row_counts, scalar_column

from exort.telemetry.live_writer import LiveConsumer, LiveSpec, RerunWriter
from exort.telemetry.ring import Ring, SampleLayout
from exort.telemetry.sinks import SinkSpec


def test_overflow_drops_oldest_and_counts(tmp_path: Path) -> None:
    """The consumer fed by hand, in time and then too late: the gap is logged and no period spans it."""
    lay = layout()
    ring = Ring(lay, 100)
    reader = ring.reader("rerun")
    path = tmp_path / "overflow.rrd"
    consumer = LiveConsumer(LiveSpec(lay, [SinkSpec("save", str(path))], "overflow"))
    push_rows(ring, rows(lay, 0, 50))
    consumer.consume(*reader.drain())
    push_rows(ring, rows(lay, 50, 250))  # 250 rows into a ring of 100 while the writer is "stuck"
    consumer.consume(*reader.drain())  # the newest 100 rows
    consumer.finish()
    assert reader.dropped == 150
    counts = row_counts(path)
    assert counts["/joints/elbow_flexion/position"] == 150
    t, _ = scalar_column(path, "/joints/elbow_flexion/position")
    expected = np.concatenate((np.arange(0, 50), np.arange(200, 300))) * 1e-3  # the oldest went, in order
    np.testing.assert_allclose(t, expected, atol=1e-9)
    assert counts["/log/state"] == 2  # the first run state and the warning about the dropped rows
    _, timing = scalar_column(path, "/timing/cycle")
    assert np.isnan(timing[50, 0])  # no "period" across the gap
    np.testing.assert_allclose(np.delete(timing[1:, 0], 49), 1000.0, rtol=1e-6)


def started_writer(tmp_path: Path, name: str, capacity: int) -> tuple[SampleLayout, Ring, Path, RerunWriter]:
    """A started Rerun writer saving ``name``.rrd from a new ring of ``capacity`` rows."""
    lay = layout()
    ring = Ring(lay, capacity)
    path = tmp_path / f"{name}.rrd"
    writer = RerunWriter(ring, LiveSpec(lay, [SinkSpec("save", str(path))], name))
    writer.start()
    assert writer.pid is not None
    return lay, ring, path, writer


def test_a_stuck_writer_process_never_holds_up_the_producer(tmp_path: Path) -> None:
    """The writer process stopped (SIGSTOP) while 250 rows go into a ring of 100: the producer goes on, the
    oldest 150 rows are lost and counted in the summary, the newest 100 reach the file."""
    lay, ring, path, writer = started_writer(tmp_path, "stuck", 100)
    for tid in os.listdir(f"/proc/{writer.pid}/task"):  # Rerun's threads too: a waking loop preempts each at once
        assert os.sched_getscheduler(int(tid)) == os.SCHED_IDLE
    os.kill(writer.pid, signal.SIGSTOP)
    try:
        push_rows(ring, rows(lay, 0, 250))
    finally:
        os.kill(writer.pid, signal.SIGCONT)
    writer.close()
    summary = writer.summary()
    assert writer.error is None and summary["dropped"] == 150 and summary["rows"] == 100
    t, _ = scalar_column(path, "/joints/elbow_flexion/position")
    np.testing.assert_allclose(t, np.arange(150, 250) * 1e-3, atol=1e-9)


def test_ctrl_c_does_not_kill_the_writer_process(tmp_path: Path) -> None:
    """Ctrl-C goes to the whole process group; the loop turns it into a controlled stop, so the writer
    process must outlive it and still flush everything."""
    lay, ring, path, writer = started_writer(tmp_path, "sigint", 1024)
    os.kill(writer.pid, signal.SIGINT)
    time.sleep(0.2)
    push_rows(ring, rows(lay, 0, 300))
    writer.close()
    assert writer.error is None
    assert row_counts(path)["/joints/elbow_flexion/position"] == 300
