"""The flight recorder dumps the seconds before an injected fault, as .rrd and table, into the session folder
(the consumer fed by hand, block by block; and in its child process)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from telemetry_samples import DT, layout, push_rows, rows
from test_telemetry_rrd import FakeEventLog, FakeRecord, row_counts

from exort.telemetry.event_feed import EventFeed
from exort.telemetry.flight_recorder import FlightRecorder, FlightRecorderProcess, FlightSettings
from exort.telemetry.ring import Ring, SampleLayout, run_state_code

RATE = 1.0 / DT


def run(tmp_path: Path, *, fault_cycle: int | None, total: int, state: str = "FAULT") -> FlightRecorder:
    """Push ``total`` cycles (``state`` from ``fault_cycle`` on) through a recorder fed every 200 rows, as its
    process does: the new events first, then the rows drained."""
    lay = layout()
    ring = Ring(lay, 1024)
    reader = ring.reader("flight")
    log = FakeEventLog()
    feed = EventFeed(log)
    rec = FlightRecorder(lay, tmp_path, FlightSettings(RATE, seconds=2.0, post_s=0.5), margin_rows=ring.capacity)
    for start in range(0, total, 200):
        block = rows(lay, start, 200)
        if fault_cycle is not None and start + 200 > fault_cycle:
            lay.view(block, "run_state")[max(0, fault_cycle - start):] = run_state_code(state)
            if start <= fault_cycle:
                log.records.append(FakeRecord("fault", fault_cycle, "torque_limit"))
        push_rows(ring, block)
        rec.message((feed.take(), None))
        rec.consume(*reader.drain())
    assert rec.finish() == {"dumps": [d.as_dict() for d in rec.dumps]}
    return rec


def test_dump_on_fault_holds_the_seconds_before(tmp_path: Path) -> None:
    fault = 6000  # t = 6.0 s, after more than the 2 s history has wrapped the recorder's buffer twice
    rec = run(tmp_path, fault_cycle=fault, total=8000)
    assert len(rec.dumps) == 1
    d = rec.dumps[0]
    assert d.cause == "FAULT: fault torque_limit on elbow_flexion" and d.cycle == fault
    assert d.rrd.parent == tmp_path and d.rrd.exists() and d.table.exists()
    table = np.loadtxt(d.table, delimiter=",", skiprows=1)
    lay = layout()
    header = d.table.read_text().splitlines()[0].split(",")
    assert header == lay.labels()
    cycles = table[:, lay.slice("cycle")][:, 0]
    # every cycle from 2 s before the fault to 0.5 s after, in order, none missing
    np.testing.assert_array_equal(cycles, np.arange(fault - 2000, fault + 501))
    # the table holds the very samples the loop pushed (values, not just cycle numbers)
    np.testing.assert_array_equal(table, rows_with_fault(lay, fault - 2000, 2501, fault))
    states = table[:, lay.slice("run_state")][:, 0]
    assert np.all(states[cycles < fault] == run_state_code("RUNNING"))
    assert np.all(states[cycles >= fault] == run_state_code("FAULT"))
    counts = row_counts(d.rrd)
    assert counts["/joints/elbow_flexion/position"] == 2501
    assert counts["/log/events"] == 2  # the safety record in the window and the dump's cause


def rows_with_fault(lay: SampleLayout, start: int, count: int, fault: int) -> np.ndarray:
    block = rows(lay, start, count)
    lay.view(block, "run_state")[fault - start:] = run_state_code("FAULT")
    return block


def test_estop_dumps_and_a_fault_free_run_does_not(tmp_path: Path) -> None:
    clean = run(tmp_path / "clean", fault_cycle=None, total=3000)
    assert clean.dumps == [] and not (tmp_path / "clean").exists()
    estop = run(tmp_path / "estop", fault_cycle=1000, total=1200, state="ESTOP")  # ends 0.2 s after it
    assert [d.cause.split(":")[0] for d in estop.dumps] == ["ESTOP"]
    assert estop.dumps[0].rows == 1200  # the pending dump is written at the end with what there is


def test_manual_trigger_in_the_recorder_process(tmp_path: Path) -> None:
    """``trigger`` in the loop's process reaches the recorder's child, which dumps at ``close``."""
    lay = layout()
    ring = Ring(lay, 1024)
    rec = FlightRecorderProcess(ring, tmp_path, FlightSettings(RATE, seconds=1.0, post_s=0.0))
    rec.start()
    assert rec.child.pid is not None
    assert {os.sched_getscheduler(int(t)) for t in os.listdir(f"/proc/{rec.child.pid}/task")} == {os.SCHED_IDLE}
    push_rows(ring, rows(lay, 0, 500))
    rec.trigger("loop exception: ZeroDivisionError")
    rec.close()
    assert rec.error is None
    dumps = rec.summary()["dumps"]
    assert isinstance(dumps, list) and len(dumps) == 1
    assert dumps[0]["rows"] == 500 and dumps[0]["rrd"].startswith("flight_1_loop_exception")
    assert (tmp_path / dumps[0]["rrd"]).is_file() and (tmp_path / dumps[0]["table"]).is_file()


def test_a_dump_that_cannot_be_written_is_reported_in_the_summary(tmp_path: Path) -> None:
    """A dump pending at the end of the run is written by ``close``, after the loop stopped watching the
    recorder: if it fails, the session summary and its printed line say so."""
    from exort.telemetry.run_telemetry import format_telemetry

    blocked = tmp_path / "a_file_not_a_folder"
    blocked.write_text("")
    lay = layout()
    ring = Ring(lay, 1024)
    rec = FlightRecorderProcess(ring, blocked, FlightSettings(RATE, seconds=1.0, post_s=0.5))
    rec.start()
    push_rows(ring, rows_with_fault(lay, 0, 1200, 1000))  # ends 0.2 s after the fault: the dump is pending
    rec.close()
    summary = rec.summary()
    assert summary["dumps"] == [] and rec.error is not None
    assert summary["error"] == str(rec.error)
    assert f"flight recorder failed: {rec.error}" in format_telemetry({"sinks": [], "flight_recorder": summary})


def test_under_lockstep_the_recorder_process_keeps_the_normal_policy(tmp_path: Path) -> None:
    """``idle=False`` (``exort run --fast``): nothing to preempt, and an idle child would only starve."""
    rec = FlightRecorderProcess(Ring(layout(), 64), tmp_path, FlightSettings(RATE, seconds=1.0), idle=False)
    rec.start()
    assert rec.child.pid is not None and os.sched_getscheduler(rec.child.pid) == os.SCHED_OTHER
    rec.close()
    assert rec.error is None
