"""A session record as Parquet: ``cycles.parquet`` (one row per control cycle) and ``events.parquet``.

``record_to_parquet(folder)`` reads a record folder (``record.py``: ``meta.json``, ``cycles.f64``,
``events.jsonl``, ``summary.json``) and writes both tables beside it, atomically (a temporary file, then
a rename), so a reader never sees half a file:

- ``cycles.parquet``: the record's columns with types. Counts and indices (``cycle``, ``exercise``,
  ``repetition``, ``segment``, ``overruns``) are int64. The codes (``run_state``, ``action``,
  ``write_status``) are dictionary columns that carry their names. Everything else is float64. Each
  field's metadata holds its ``unit``; the schema's metadata holds the session's ``meta.json`` and the
  code tables (``CODE_TABLES``).
- ``events.parquet``: the safety event log, one row per event, with the wall time as a UTC timestamp.

A torn last row or event line (a killed process) is left out, as ``read_record`` does. Units are the
record's: s, rad, rad/s, N·m. Offline work: never called from the control cycle.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from exort.records.record import CODE_TABLES, META, SUMMARY, read_record
from exort.records.replay import EVENTS
from hal.types import FloatArray

CYCLES_PARQUET = "cycles.parquet"
EVENTS_PARQUET = "events.parquet"
#: channels that hold whole numbers
INTEGER_CHANNELS = ("cycle", "exercise", "repetition", "segment", "overruns")
#: the event log's text columns
EVENT_TEXT = ("kind", "before", "after", "event", "cause", "source", "reaction", "joint", "message")


def _column(label: str, values: FloatArray) -> pa.Array:
    if label in CODE_TABLES:
        names = CODE_TABLES[label]
        codes = np.where(np.isfinite(values), values, -1).astype(np.int64)
        valid = (codes >= 0) & (codes < len(names))
        indices = pa.array(np.where(valid, codes, 0).astype(np.int8), mask=~valid)
        return pa.DictionaryArray.from_arrays(indices, pa.array(names))
    if label in INTEGER_CHANNELS:
        return pa.array(values.astype(np.int64))
    return pa.array(values, type=pa.float64())


def cycles_table(folder: Path) -> pa.Table:
    """The per-cycle table of a record folder, typed, with units and code tables in the schema."""
    labels, rows = read_record(folder)
    meta = json.loads((folder / META).read_text())
    units: dict[str, Any] = meta.get("units", {})
    fields, arrays = [], []
    for i, label in enumerate(labels):
        array = _column(label, rows[:, i])
        unit = units.get(label, units.get(label.split(".")[0], ""))
        unit = unit if isinstance(unit, str) else ""
        fields.append(pa.field(label, array.type, metadata={"unit": unit}))
        arrays.append(array)
    schema = pa.schema(fields, metadata={"exort.meta": json.dumps(meta), "exort.codes": json.dumps(CODE_TABLES)})
    return pa.Table.from_arrays(arrays, schema=schema)


def _event_lines(folder: Path) -> list[dict[str, Any]]:
    path = folder / EVENTS
    events: list[dict[str, Any]] = []
    if path.is_file():
        for line in path.read_text().splitlines():
            if line.strip():
                try:
                    events.append(json.loads(line))
                except json.JSONDecodeError:
                    break  # a line cut by a crash: everything before it is kept
    return events


def events_table(folder: Path) -> pa.Table:
    """The event log of a record folder: cycle, UTC wall time, the text columns, value and limit."""
    events = _event_lines(folder)

    def number(e: dict[str, Any], key: str) -> float | None:
        v = e.get(key)
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None

    columns: dict[str, pa.Array] = {
        "cycle": pa.array([e.get("cycle") for e in events], type=pa.int64()),
        "t_wall": pa.array([None if number(e, "t_wall") is None else round(float(e["t_wall"]) * 1e6)
                            for e in events], type=pa.timestamp("us", tz="UTC")),
    }
    for key in EVENT_TEXT:
        columns[key] = pa.array([None if e.get(key) in (None, "") else str(e[key]) for e in events],
                                type=pa.string()).dictionary_encode()
    for key in ("value", "limit"):
        columns[key] = pa.array([number(e, key) for e in events], type=pa.float64())
    return pa.table(columns)


def _write_atomic(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(table, tmp, compression="zstd")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def record_to_parquet(folder: str | Path) -> tuple[Path, Path]:
    """Write ``cycles.parquet`` and ``events.parquet`` into a record folder; returns their paths.

    Raises:
        FileNotFoundError, ValueError: as ``read_record`` (no table, no or bad ``meta.json``).
    """
    folder = Path(folder)
    cycles, events = folder / CYCLES_PARQUET, folder / EVENTS_PARQUET
    _write_atomic(cycles_table(folder), cycles)
    _write_atomic(events_table(folder), events)
    return cycles, events


def has_parquet(folder: Path) -> bool:
    """True when both tables exist and are newer than the record's table and summary."""
    sources = [p for p in (folder / "cycles.f64", folder / SUMMARY, folder / EVENTS) if p.exists()]
    newest = max((p.stat().st_mtime for p in sources), default=0.0)
    return all((folder / name).is_file() and (folder / name).stat().st_mtime >= newest
               for name in (CYCLES_PARQUET, EVENTS_PARQUET))
