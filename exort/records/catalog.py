"""Every session record under a folder, as SQL: DuckDB views over the records' Parquet tables.

``open_catalog(root)`` finds the record folders under ``root`` (any depth; a folder with ``meta.json``
and ``cycles.f64``), writes the Parquet tables of any record that lacks them or is newer
(``parquet.record_to_parquet``, with a progress bar), and returns a DuckDB connection with three views:

- ``sessions``: one row per record, with ``folder``, ``started`` and ``session``. It also has
  ``patient`` (the profile's name), ``controller``, ``backend``, ``policy``, ``outcome``,
  ``duration_s``, ``repetitions_done``, ``repetitions_planned``, ``final_state``, ``faults`` and
  ``peak_torque_nm`` (the largest over the joints).
- ``cycles``: every record's per-cycle rows, with ``folder``. A record without a column gets nulls.
- ``events``: every record's safety events, with ``folder``.

A record that cannot be read (no ``meta.json``, bad JSON) is skipped with a one-line warning naming it.
Units as in the records: s, rad, rad/s, N·m. Offline work.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import duckdb
import pyarrow as pa

from exort.progress import progress
from exort.records.parquet import CYCLES_PARQUET, EVENTS_PARQUET, has_parquet, record_to_parquet
from exort.records.record import META, SUMMARY, TABLE
from hal.errors import ConfigError


def record_folders(root: Path) -> list[Path]:
    """The record folders under ``root`` (``root`` itself when it is one), sorted by path."""
    if not root.is_dir():
        what = "is a file, not a folder" if root.exists() else "not found"
        raise ConfigError(f"records folder {root} {what}")
    found = {p.parent for p in root.rglob(META) if (p.parent / TABLE).is_file()}
    return sorted(found)


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    data = json.loads(path.read_text())
    return data if isinstance(data, dict) else {}


def _session_row(folder: Path) -> dict[str, Any]:
    meta, summary = _read_json(folder / META), _read_json(folder / SUMMARY)
    safety = summary.get("safety") or {}
    events = safety.get("events") or []
    peaks = summary.get("peak_torque_nm") or {}
    return {
        "folder": str(folder), "started": meta.get("started"), "session": meta.get("session"),
        "patient": Path(str(meta.get("patient", ""))).stem or None, "controller": meta.get("controller"),
        "backend": meta.get("backend"), "policy": meta.get("policy"), "outcome": summary.get("outcome"),
        "duration_s": summary.get("duration_s"), "repetitions_done": summary.get("repetitions_done"),
        "repetitions_planned": summary.get("repetitions_planned"), "final_state": safety.get("final_state"),
        "faults": sum(1 for e in events if e.get("kind") == "fault") if summary else None,
        "peak_torque_nm": max((abs(float(v)) for v in peaks.values()), default=None) if peaks else None,
    }


def _convert(folders: list[Path]) -> list[Path]:
    """Write missing or stale Parquet tables; returns the folders that have them."""
    stale = [f for f in folders if not has_parquet(f)]
    ready, converted = [], 0
    with progress(len(stale), "Parquet tables", unit=" records") as bar:
        for folder in folders:
            if folder in stale:
                try:
                    record_to_parquet(folder)
                except (OSError, ValueError) as exc:
                    bar.write(f"exort runs: skipping {folder}: {exc}")
                    continue
                converted += 1
                bar.update_to(converted)
            ready.append(folder)
    if converted:
        print(f"exort runs: {converted} record(s) converted to Parquet", file=sys.stderr)
    return ready


def _view(con: duckdb.DuckDBPyConnection, name: str, files: list[Path]) -> None:
    if not files:
        con.execute(f"CREATE VIEW {name} AS SELECT NULL::VARCHAR AS folder WHERE false")
        return
    listing = ", ".join("'" + str(f).replace("'", "''") + "'" for f in files)
    con.execute(
        f"CREATE VIEW {name} AS SELECT regexp_replace(filename, '/[^/]+$', '') AS folder, * EXCLUDE (filename) "
        f"FROM read_parquet([{listing}], filename = true, union_by_name = true)"
    )


def open_catalog(root: str | Path) -> duckdb.DuckDBPyConnection:
    """A DuckDB connection (in memory) with the ``sessions``, ``cycles`` and ``events`` views of the
    records under ``root`` (see the module docstring)."""
    folders = _convert(record_folders(Path(root)))
    rows = []
    for folder in folders:
        try:
            rows.append(_session_row(folder))
        except (OSError, ValueError) as exc:
            print(f"exort runs: skipping {folder}: {exc}", file=sys.stderr)
    con = duckdb.connect()
    sessions = pa.Table.from_pylist(rows) if rows else pa.table({"folder": pa.array([], pa.string())})
    con.register("sessions_table", sessions)
    con.execute("CREATE VIEW sessions AS SELECT * FROM sessions_table")
    _view(con, "cycles", [f / CYCLES_PARQUET for f in folders])
    _view(con, "events", [f / EVENTS_PARQUET for f in folders])
    return con
