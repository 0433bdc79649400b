"""The session record: a per-cycle binary table written while the session runs, plus JSON metadata and summary.

A record is a directory::

    meta.json      written at start (atomically): session, patient, controller, rate, ``columns`` (one
                   label per column, ``SampleLayout.labels()``), ``units`` per channel and ``table``
                   (the table's file name, dtype and row width)
    cycles.f64     one row per control cycle: ``len(columns)`` little-endian float64 values, rows back to
                   back, no header; appended by a background thread that drains its own ring reader and
                   flushes to the OS at least every ``flush_s`` (1 s), so a killed process leaves a
                   readable table up to its last second
    summary.json   written at the end (atomically: temporary file, then rename)

Why binary (``docs/design-notes.md``): appending raw rows is crash-safe by construction (a kill can only
tear the last row, which ``read_record`` drops), and it costs a memory copy, where formatting a
1 kHz × ~130-column CSV cost ~27 ms of GIL-held work per simulated second, which delayed the control
loop's wake-ups. ``exort export SESSION_DIR --csv FILE`` writes the CSV for people who want one.

The writer thread never touches the control loop: it only drains its ``RingReader``. Rows lost because
the writer fell more than the ring's capacity behind are counted (``dropped``) and show as a gap in the
``cycle`` column. An exception in the thread is stored in ``error``; the loop checks it every cycle
(``ControlLoop.watch``) and stops the run.
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from exort.telemetry.ring import FloatArray, Ring

#: the table's file name in a record directory, and its element type (little-endian float64)
TABLE = "cycles.f64"
DTYPE = np.dtype("<f8")
META = "meta.json"
SUMMARY = "summary.json"


class SessionRecord:
    """Writes ``ring``'s rows to ``directory/cycles.f64`` from a background thread.

    Args:
        ring: the loop's telemetry ring (a reader named ``"record"`` is registered here, from the
            oldest row still held).
        directory: the record directory (created).
        flush_s: flush the file to the OS at least this often [s].
        chunk_rows: rows drained and written per GIL hold (a memory copy of ``chunk_rows`` × width × 8 bytes:
            ~6 µs for 64 rows of 112 columns, against ~160 µs for 8 rows formatted as CSV).

    Attributes:
        error: the writer thread's exception, or None.
        rows: rows written; dropped: rows lost by falling behind.
    """

    def __init__(self, ring: Ring, directory: str | Path, *, flush_s: float = 1.0, chunk_rows: int = 64) -> None:
        self.ring = ring
        self.directory = Path(directory)
        self.table_path = self.directory / TABLE
        self.meta_path = self.directory / META
        self.summary_path = self.directory / SUMMARY
        self.flush_s = flush_s
        self.chunk_rows = chunk_rows
        self.reader = ring.reader("record")
        self.error: BaseException | None = None
        self.rows = 0
        self.dropped = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._file: Any = None

    def start(self, meta: dict[str, Any]) -> None:
        """Create the directory, write ``meta.json``, create the empty table and start the writer thread."""
        self.directory.mkdir(parents=True, exist_ok=True)
        layout = self.ring.layout
        meta = {
            **meta,
            "columns": layout.labels(),
            "units": {name: ch.unit for name, ch in layout.channels.items()},
            "table": {"file": TABLE, "dtype": DTYPE.str, "row_width": layout.width},
        }
        _write_json(self.meta_path, meta)
        self._file = open(self.table_path, "wb", buffering=1 << 20)  # noqa: SIM115 (closed in close())
        self._thread = threading.Thread(target=self._run, name="exort-record", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            last_flush = time.monotonic()
            while not self._stop.is_set():
                wrote = self._write_some()
                now = time.monotonic()
                if now - last_flush >= self.flush_s:
                    self._file.flush()
                    last_flush = now
                if wrote < self.chunk_rows:
                    self._stop.wait(0.02)
                else:
                    time.sleep(0)  # let the control loop take the GIL between chunks
        except BaseException as exc:  # stored for the loop, which stops the run
            self.error = exc

    def _write_some(self) -> int:
        rows, dropped = self.reader.drain(self.chunk_rows)
        self.dropped += dropped
        if len(rows):
            self._file.write(np.ascontiguousarray(rows, dtype=DTYPE).data)
            self.rows += len(rows)
        return len(rows)

    def close(self) -> None:
        """Stop the thread, write every remaining row, flush and close. Idempotent.

        Never raises: a failure to write (a full disk shows at the final flush) is stored in ``error``, as
        the thread's own is, and the file is closed anyway, so the caller still closes the rest of the
        session's telemetry and writes its summary.
        """
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._file is not None and not self._file.closed:
            try:
                if self.error is None:
                    while self._write_some():
                        pass
                self._file.flush()
            except Exception as exc:
                if self.error is None:
                    self.error = exc
            finally:
                with contextlib.suppress(OSError):  # closes the descriptor even when its flush fails again
                    self._file.close()

    def write_summary(self, summary: dict[str, Any]) -> None:
        """Write ``summary.json`` (atomically)."""
        _write_json(self.summary_path, {**summary, "record_rows": self.rows, "record_dropped": self.dropped})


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
