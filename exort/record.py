"""The session record: a per-cycle CSV written while the session runs, plus JSON metadata and summary.

A record is a directory::

    meta.json      written at start: session, patient, controller, rate, channel units
    cycles.csv     one row per control cycle, header = ``SampleLayout.labels()``; appended by a
                   background thread that drains its own ring reader and flushes at least every
                   ``flush_s`` (1 s), so a killed process leaves a readable table up to its last second
    summary.json   written at the end (atomically: temporary file, then rename)

The writer thread never touches the control loop: it only drains its ``RingReader``. Rows lost because
the writer fell more than the ring's capacity behind are counted (``dropped``) and show as a gap in the
``cycle`` column. An exception in the thread is stored in ``error``; the loop checks it every cycle
(``ControlLoop.watch``) and stops the run. CSV formatting holds the GIL, so the writer formats small
chunks (``chunk_rows``) and yields between them to keep the loop's wake-up latency low.

``read_record`` reads a (possibly truncated) ``cycles.csv`` back, ignoring an incomplete last line.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from exort.telemetry.ring import FloatArray, Ring


class SessionRecord:
    """Writes ``ring``'s rows to ``directory/cycles.csv`` from a background thread.

    Args:
        ring: the loop's telemetry ring (a reader named ``"record"`` is registered here, from the
            oldest row still held).
        directory: the record directory (created).
        flush_s: flush the file to the OS at least this often [s].
        chunk_rows: rows formatted per GIL hold.
        fmt: printf format of one value (``%.8g``: 8 significant digits).

    Attributes:
        error: the writer thread's exception, or None.
        rows: rows written; dropped: rows lost by falling behind.
    """

    def __init__(
        self, ring: Ring, directory: str | Path, *, flush_s: float = 1.0, chunk_rows: int = 8, fmt: str = "%.8g"
    ) -> None:
        self.ring = ring
        self.directory = Path(directory)
        self.csv_path = self.directory / "cycles.csv"
        self.meta_path = self.directory / "meta.json"
        self.summary_path = self.directory / "summary.json"
        self.flush_s = flush_s
        self.chunk_rows = chunk_rows
        self._row_fmt = ",".join([fmt] * ring.layout.width) + "\n"
        self.reader = ring.reader("record")
        self.error: BaseException | None = None
        self.rows = 0
        self.dropped = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._file: Any = None

    def start(self, meta: dict[str, Any]) -> None:
        """Create the directory, write ``meta.json`` and the CSV header, and start the writer thread."""
        self.directory.mkdir(parents=True, exist_ok=True)
        layout = self.ring.layout
        meta = {
            **meta,
            "columns": layout.labels(),
            "units": {name: ch.unit for name, ch in layout.channels.items()},
        }
        _write_json(self.meta_path, meta)
        self._file = open(self.csv_path, "w", buffering=1 << 20)  # noqa: SIM115 (closed in close())
        self._file.write(",".join(layout.labels()) + "\n")
        self._file.flush()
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
                if not wrote:
                    self._stop.wait(0.02)
                else:
                    time.sleep(0)  # let the control loop take the GIL between chunks
        except BaseException as exc:  # stored for the loop, which stops the run
            self.error = exc

    def _write_some(self) -> int:
        rows, dropped = self.reader.drain(self.chunk_rows)
        self.dropped += dropped
        if len(rows):
            self._file.write((self._row_fmt * len(rows)) % tuple(rows.ravel().tolist()))
            self.rows += len(rows)
        return len(rows)

    def close(self) -> None:
        """Stop the thread, write every remaining row, flush and close. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._file is not None and not self._file.closed:
            if self.error is None:
                while self._write_some():
                    pass
            self._file.flush()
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


def read_record(csv_path: str | Path) -> tuple[list[str], FloatArray]:
    """Read ``cycles.csv``: (column labels, (rows, columns) table). An incomplete last line (a process
    killed mid-write) is ignored; an empty table has zero rows."""
    text = Path(csv_path).read_text()
    lines = text.split("\n")
    header = lines[0].split(",")
    body = lines[1:]
    if body and not text.endswith("\n"):
        body = body[:-1]  # the last line was cut
    body = [ln for ln in body if ln]
    width = len(header)
    if not body:
        return header, np.zeros((0, width))
    table = np.array([[float(x) for x in ln.split(",")] for ln in body])
    return header, table
