"""The session record: a per-cycle binary table written while the session runs, plus JSON metadata and summary.

A record is a directory::

    meta.json      written at start (atomically): session, patient, controller, rate, ``columns`` (one
                   label per column, ``SampleLayout.labels()``), ``units`` per channel, ``table``
                   (the table's file name, dtype and row width) and ``codes`` (``CODE_TABLES``)
    cycles.f64     one row per control cycle: ``len(columns)`` little-endian float64 values, rows back to
                   back, no header; appended by a child process that drains its own reader of the loop's
                   shared-memory ring (``telemetry.child``, 20 Hz) and hands every block to the OS at once;
                   when ``exort run`` or its process group is killed, the orphaned writer drains the rest
                   before it exits, so the table ends at the last row the loop produced
    summary.json   written at the end (atomically: temporary file, then rename)

``RecordWriter`` appends the rows from a child process, which shares nothing with the loop but the ring's
memory; its exception (a full disk) or its death is stored in ``error``, which the loop checks every cycle
(``ControlLoop.watch``). Rows lost because the writer fell more than the ring's capacity behind are counted
(``dropped``) and show as a gap in the ``cycle`` column. ``read_record`` reads a table back, dropping a torn
last row; ``exort export SESSION_DIR --csv FILE`` writes it as CSV. Why a raw binary table and a child
process: ``docs/design-notes.md`` (Telemetry). Nothing here runs in the control cycle.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from exort.telemetry.child import ChildBacked, ChildDrain
from exort.telemetry.ring import ACTIONS, RUN_STATES, WRITE_STATUSES, FloatArray, Ring, SampleLayout
from hal.errors import ConfigError

#: the table's file name in a record directory, and its element type (little-endian float64)
TABLE = "cycles.f64"
DTYPE = np.dtype("<f8")
META = "meta.json"
#: the coded channels and the names of their codes (code = index; −1 is unknown), in ``meta.json`` as ``codes``
CODE_TABLES: dict[str, tuple[str, ...]] = {
    "run_state": RUN_STATES, "action": ACTIONS, "write_status": WRITE_STATUSES,
}
SUMMARY = "summary.json"


class TableWriter:
    """The record writer's consumer, in the child process: appends raw rows to ``path``.

    Args:
        path: the table file, created empty by ``RecordWriter.start`` (opened to append: never truncated).
        flush_s: flush to the OS at least this often [s] while rows arrive.
    """

    def __init__(self, path: str | Path, flush_s: float) -> None:
        self.flush_s = flush_s
        self.rows = 0
        self._file = open(path, "ab", buffering=1 << 20)  # noqa: SIM115 (closed in finish())
        self._last_flush = time.monotonic()

    @classmethod
    def factory(cls, path: str | Path, flush_s: float) -> functools.partial[TableWriter]:
        """A picklable ``telemetry.child.Factory`` (the layout is not needed: rows are written as they are)."""
        return functools.partial(_table_writer, str(path), flush_s)

    def consume(self, rows: FloatArray, dropped: int) -> None:
        self._file.write(np.ascontiguousarray(rows, dtype=DTYPE).data)
        self.rows += len(rows)
        now = time.monotonic()
        if now - self._last_flush >= self.flush_s:
            self._file.flush()
            self._last_flush = now

    def finish(self) -> dict[str, Any]:
        """Flush and close (closed even when the flush fails: a full disk shows here)."""
        try:
            self._file.flush()
        finally:
            with contextlib.suppress(OSError):  # closes the descriptor even when its flush fails again
                self._file.close()
        return {"rows_written": self.rows}


def _table_writer(path: str, flush_s: float, layout: SampleLayout) -> TableWriter:
    return TableWriter(path, flush_s)


class RecordWriter(ChildBacked):
    """Writes ``ring``'s rows to ``directory/cycles.f64`` from a child process (``telemetry.child``).

    Args:
        ring: the loop's telemetry ring (a reader named ``"record"`` is registered here, from the
            oldest row still held).
        directory: the record directory (created if missing; it must not hold a record).
        flush_s: flush the file to the OS at least this often [s] (0: every block).

    Attributes:
        error: the writer's exception (a full disk is an ``OSError``), or its death; None while it is well.
        rows: rows written; dropped: rows lost by falling behind (both known after ``close``).
    """

    def __init__(self, ring: Ring, directory: str | Path, *, flush_s: float = 0.0) -> None:
        self.ring = ring
        self.directory = Path(directory)
        self.table_path = self.directory / TABLE
        self.meta_path = self.directory / META
        self.summary_path = self.directory / SUMMARY
        self.rows = 0
        self.dropped = 0
        self.child = ChildDrain(ring, "record", TableWriter.factory(self.table_path, flush_s), rate_hz=20.0)

    def start(self, meta: dict[str, Any]) -> None:
        """Create the directory, claim it (create the empty table, ``O_EXCL``), write ``meta.json``, start
        the writer process.

        Raises:
            ConfigError: the directory holds a record already (its table or ``meta.json``).
            OSError: the table cannot be created.
        """
        self.directory.mkdir(parents=True, exist_ok=True)
        check_not_a_record(self.directory)
        try:
            os.close(os.open(self.table_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
        except FileExistsError:  # of two writers claiming one directory, exactly one gets here first
            raise _taken(self.directory, TABLE) from None
        layout = self.ring.layout
        meta = {
            **meta,
            "columns": layout.labels(),
            "units": {name: ch.unit for name, ch in layout.channels.items()},
            "table": {"file": TABLE, "dtype": DTYPE.str, "row_width": layout.width},
            "codes": {name: list(names) for name, names in CODE_TABLES.items()},
        }
        _write_json(self.meta_path, meta)
        self.child.start()

    def close(self) -> None:
        """Let the writer write every remaining row, flush and close. Idempotent.

        Never raises: a failure to write (a full disk shows at the final flush) is stored in ``error``, as
        a failure while running is, so the caller still closes the rest of the session's telemetry and
        writes its summary.
        """
        self.child.close()
        self.rows = int(self.child.summary.get("rows_written", self.rows))
        self.dropped = int(self.child.summary.get("dropped", self.dropped))

    def write_summary(self, summary: dict[str, Any]) -> None:
        """Write ``summary.json`` (atomically)."""
        _write_json(self.summary_path, {**summary, "record_rows": self.rows, "record_dropped": self.dropped})


def check_not_a_record(directory: Path) -> None:
    """Refuse a directory that holds a session record already (its table or its ``meta.json``).

    Raises:
        ConfigError: naming the directory and the record file found in it.
    """
    for name in (TABLE, META):
        if os.path.lexists(directory / name):
            raise _taken(directory, name)


def _taken(directory: Path, name: str) -> ConfigError:
    return ConfigError(f"holds a session record already ({name}); give a new folder", file=str(directory))


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=_jsonable) + "\n")
    os.replace(tmp, path)


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return str(value)


def read_record(path: str | Path) -> tuple[list[str], FloatArray]:
    """Read a session record: (column labels, (rows, columns) table).

    ``path`` is the record directory (or its ``cycles.f64``); the labels come from its ``meta.json``.
    A torn last row (a process killed mid-write) is ignored; an empty table has zero rows.

    Raises:
        FileNotFoundError: no table or no ``meta.json``.
        ValueError: ``meta.json`` has no column list, or names another table format.
    """
    path = Path(path)
    directory = path if path.is_dir() else path.parent
    table = directory / TABLE
    try:
        meta = json.loads((directory / META).read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{directory / META} is not valid JSON ({exc})") from None
    labels = meta.get("columns")
    if not isinstance(labels, list) or not labels:
        raise ValueError(f"{directory / META} has no 'columns' list")
    fmt = meta.get("table", {"file": TABLE, "dtype": DTYPE.str})
    if fmt.get("file") != TABLE or np.dtype(fmt.get("dtype")) != DTYPE:
        raise ValueError(f"{directory / META}: table {fmt} is not a {TABLE} of {DTYPE.str}")
    width = len(labels)
    data = table.read_bytes()
    rows = len(data) // (width * DTYPE.itemsize)
    values = np.frombuffer(data, dtype=DTYPE, count=rows * width).reshape(rows, width)
    return [str(x) for x in labels], values.astype(np.float64)
