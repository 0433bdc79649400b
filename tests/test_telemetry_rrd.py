"""The Rerun writer: an .rrd written through the live writer thread reads back with the Rerun SDK."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader
from telemetry_samples import JOINTS, layout, push_rows, rows

from exort.paths import DEFAULT_ROBOT
from exort.telemetry.entities import LOG_EVENTS, LOG_STATE, ROBOT_DESIRED, ROBOT_MEASURED, plan_groups
from exort.telemetry.live_writer import LIVE_FLUSH_S, LiveConsumer, LiveSpec, RerunWriter
from exort.telemetry.rerun_writer import numeric_fields
from exort.telemetry.ring import Ring
from exort.telemetry.sinks import SinkSpec

URDF = DEFAULT_ROBOT.parent / "exo5.urdf"


def row_counts(path: Path) -> dict[str, int]:
    """Temporal rows per entity in an .rrd file."""
    counts: dict[str, int] = {}
    for chunk in RrdReader(path).stream():
        if not chunk.is_static:
            counts[chunk.entity_path] = counts.get(chunk.entity_path, 0) + chunk.num_rows
    return counts


def scalar_column(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(time [s], scalars (k, m)) of a scalar entity, sorted by time."""
    times, values = [], []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        t = batch.column("time").cast(pa.int64()).to_numpy() * 1e-9
        v = np.array(batch.column("Scalars:scalars").to_pylist(), dtype=float)
        times.append(t)
        values.append(v)
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], np.concatenate(values)[order]


@dataclass
class FakeRecord:
    """The part of ``safety.events.EventRecord`` that the writer reads."""

    kind: str
    cycle: int
    cause: str

    def message(self, joint_names: list[str]) -> str:
        return f"{self.kind} {self.cause} on {joint_names[3]}"


@dataclass
class FakeEventLog:
    records: list[FakeRecord] = field(default_factory=list)
    joint_names: list[str] = field(default_factory=lambda: list(JOINTS))


def write_session(path: Path, cycles: int, *, fault_at: int | None = None, scalar_rate_hz: float = 0.0,
                  wall_clock: bool = False) -> RerunWriter:
    """Push ``cycles`` synthetic rows through a live writer process (20 Hz) into ``path``."""
    lay = layout()
    ring = Ring(lay, 4096)
    events = FakeEventLog()
    spec = LiveSpec(lay, [SinkSpec("save", str(path))], "test", urdf=str(URDF), scalar_rate_hz=scalar_rate_hz,
                    wall_clock=wall_clock)
    writer = RerunWriter(ring, spec, events=events, rate_hz=20)
    writer.start()
    step = 500
    for start in range(0, cycles, step):
        count = min(step, cycles - start)
        block = rows(lay, start, count)
        if fault_at is not None and start + count > fault_at:
            lay.view(block, "run_state")[max(0, fault_at - start):] = 8.0  # FAULT
            if start <= fault_at:
                events.records.append(FakeRecord("fault", fault_at, "torque_limit"))
        push_rows(ring, block)
        time.sleep(0.02)  # the writer drains while the "loop" runs
    events.records.append(FakeRecord("transition", cycles - 1, "stop"))  # after the last drained row
    writer.close()
    return writer


def test_rrd_has_every_group_with_one_row_per_cycle(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    cycles = 3217  # not a multiple of the batch size
    writer = write_session(path, cycles, fault_at=2000)
    assert writer.error is None
    assert writer.summary()["dropped"] == 0
    assert writer.summary()["rows"] == cycles
    counts = row_counts(path)
    groups = plan_groups(layout())
    for j in JOINTS:
        for signal in ("position", "velocity", "error", "torque"):
            assert counts[f"/joints/{j}/{signal}"] == cycles
    for g in groups:
        assert counts[f"/{g.entity}"] == cycles, g.entity
    for key in ("s", "sigma", "K1", "K2"):
        assert f"/controller/{key}" in counts
    assert {"/timing/cycle", "/timing/compute", "/session/progress"} <= counts.keys()
    # run state: the initial RUNNING and the change to FAULT; the posted safety event
    assert counts[f"/{LOG_STATE}"] == 2
    assert counts[f"/{LOG_EVENTS}"] == 2  # the fault record and the final transition
    t_events = sorted(t for chunk in RrdReader(path).stream() if chunk.entity_path == f"/{LOG_EVENTS}"
                      for t in chunk.to_record_batch().column("time").cast(pa.int64()).to_numpy() * 1e-9)
    np.testing.assert_allclose(t_events, [2.0, (cycles - 1) * 1e-3], atol=1e-9)  # at their cycles' times
    # 3D arms at the reduced pose rate (30 Hz over 3.2 s), one row per revolute joint
    n_pose = counts[f"/{ROBOT_MEASURED}/joint_transforms"]
    assert n_pose % len(JOINTS) == 0 and 90 <= n_pose // len(JOINTS) <= 100
    assert counts[f"/{ROBOT_DESIRED}/joint_transforms"] == n_pose
    # the blueprint ships inside the file
    assert len(RrdReader(path).blueprints()) == 1


def test_rrd_values_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    cycles = 1500
    write_session(path, cycles)
    lay = layout()
    expected = rows(lay, 0, cycles)
    t, v = scalar_column(path, "/joints/elbow_flexion/position")
    i = JOINTS.index("elbow_flexion")
    np.testing.assert_allclose(t, expected[:, lay.slice("t")][:, 0], atol=1e-9)
    np.testing.assert_allclose(v[:, 0], lay.view(expected, "q")[:, i])
    np.testing.assert_allclose(v[:, 1], lay.view(expected, "q_d")[:, i])
    _, deg = scalar_column(path, "/joints/elbow_flexion/position_deg")
    np.testing.assert_allclose(deg, np.degrees(v))
    _, tq = scalar_column(path, "/joints/elbow_flexion/torque")
    np.testing.assert_allclose(tq[:, -2:], np.tile([-10.0, 10.0], (cycles, 1)))  # the limits, mirrored
    _, timing = scalar_column(path, "/timing/cycle")
    np.testing.assert_allclose(timing[1:, 0], 1000.0, rtol=1e-6)  # period 1 ms in µs, from t differences


def test_decimated_rrd_keeps_one_row_per_slot_and_every_fault(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    cycles, rate = 2345, 50.0  # 1 kHz rows: one plotted row per 20 cycles, the fault not on a slot's first row
    write_session(path, cycles, fault_at=1013, scalar_rate_hz=rate)
    counts = row_counts(path)
    plotted = (cycles - 1) // 20 + 1
    for g in plan_groups(layout()):
        assert counts[f"/{g.entity}"] == plotted, g.entity
    t, v = scalar_column(path, "/joints/elbow_flexion/position")
    np.testing.assert_allclose(t, np.arange(plotted) * 0.02, atol=1e-9)
    expected = rows(layout(), 0, cycles)[::20]
    np.testing.assert_allclose(v[:, 0], layout().view(expected, "q")[:, JOINTS.index("elbow_flexion")])
    assert counts[f"/{LOG_STATE}"] == 2  # RUNNING, and FAULT at cycle 1013 although no plotted row has it
    _, timing = scalar_column(path, "/timing/cycle")
    np.testing.assert_allclose(timing[1:, 0], 1000.0, rtol=1e-6)  # still the loop's period, not the plot's
    chunks = sum(1 for c in RrdReader(path).stream() if c.entity_path == "/timing/cycle" and not c.is_static)
    assert chunks <= math.ceil(cycles * 1e-3 / LIVE_FLUSH_S) + 1  # many rows per chunk, not one block's few


def wall_times(path: Path, entity: str) -> np.ndarray:
    """The ``wall_time`` timeline of an entity's rows [s since the epoch]."""
    out = [chunk.to_record_batch().column("wall_time").cast(pa.int64()).to_numpy() * 1e-9
           for chunk in RrdReader(path).stream() if chunk.entity_path == entity and not chunk.is_static]
    return np.sort(np.concatenate(out))


def test_wall_clock_timeline_maps_the_monotonic_stamps(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    before = time.time() - time.monotonic()
    write_session(path, 1200, wall_clock=True)
    after = time.time() - time.monotonic()
    wall = wall_times(path, "/joints/elbow_flexion/position")
    stamp = rows(layout(), 0, 1200)[:, layout().slice("stamp")][:, 0]
    offset = wall - stamp  # one offset for the whole recording, between the host's before and after
    assert np.ptp(offset) < 1e-6
    # the writer maps once, between before and after (the two differ by microseconds unless the clock steps)
    assert min(before, after) - 0.01 <= offset[0] <= max(before, after) + 0.01


def test_series_labels_carry_units() -> None:
    groups = {g.entity: g for g in plan_groups(layout())}
    assert groups["joints/elbow_flexion/position"].names == ["q [rad]", "q_d [rad]"]
    assert groups["joints/elbow_flexion/position_deg"].names == ["q [°]", "q_d [°]"]
    assert groups["joints/elbow_flexion/torque"].names[0] == "tau [N·m]"
    assert groups["timing/cycle"].names == ["period [µs]", "lateness [µs]"]


def test_can_counters_once_per_block(tmp_path: Path) -> None:
    from drivers.can_motor.master import BusCycleStats

    lay = layout()
    ring = Ring(lay, 1024)
    path = tmp_path / "can.rrd"
    stats = BusCycleStats()
    spec = LiveSpec(lay, [SinkSpec("save", str(path))], "can", bus_fields=numeric_fields(stats))
    writer = RerunWriter(ring, spec, bus_stats=stats)  # not started: its feed and the consumer, by hand
    consumer = LiveConsumer(spec)
    reader = ring.reader("by-hand")
    for k in range(3):
        stats.cycles += 100
        stats.missed_tpdos = k
        push_rows(ring, rows(lay, 100 * k, 100))
        consumer.message(writer._feed())  # what the writer's feed sends at 10 Hz, before the child drains
        consumer.consume(*reader.drain())
        consumer.consume(*reader.drain())  # nothing new: no counters either
    consumer.finish()
    t, v = scalar_column(path, "/can/stats")
    np.testing.assert_allclose(t, [0.099, 0.199, 0.299], atol=1e-9)  # each block's last row
    names = [f.name for f in dataclasses.fields(BusCycleStats)]  # every counter is numeric
    assert list(spec.bus_fields) == names
    np.testing.assert_allclose(v[:, names.index("cycles")], [100, 200, 300])
    np.testing.assert_allclose(v[:, names.index("missed_tpdos")], [0, 1, 2])


def test_rrd_reads_back_as_a_table(tmp_path: Path) -> None:
    from exort.records.rrd_table import read_rrd, series_labels

    path = tmp_path / "run.rrd"
    cycles = 800
    write_session(path, cycles, wall_clock=True)
    table = read_rrd(path, "/joints/elbow_flexion/**", index="cycle")
    assert table.num_rows == cycles
    expected = rows(layout(), 0, cycles)
    i = JOINTS.index("elbow_flexion")
    order = np.argsort(table.column("cycle").to_numpy())
    q = np.array(table.column("/joints/elbow_flexion/position:Scalars:scalars").to_pylist())[order]
    np.testing.assert_allclose(q[:, 0], layout().view(expected, "q")[:, i])
    assert "wall_time" in table.schema.names
    assert series_labels(path)["/joints/elbow_flexion/position"] == ["q [rad]", "q_d [rad]"]


def test_rrd_reader_names_a_missing_file_and_a_bad_timeline(tmp_path: Path) -> None:
    from exort.records.rrd_table import read_rrd
    from hal.errors import ConfigError

    with pytest.raises(ConfigError, match="no such Rerun recording"):
        read_rrd(tmp_path / "none.rrd")
    (tmp_path / "x.rrd").write_bytes(b"")
    with pytest.raises(ConfigError, match="index: 'frame' is not a timeline"):
        read_rrd(tmp_path / "x.rrd", index="frame")
