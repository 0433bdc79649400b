"""A minimal terminal progress bar with an ETA for long offline work (stderr, redrawn at most 10 times a second).

The ETA assumes the remaining work goes at the average rate so far: elapsed · (total − done) / done.

Silent when stderr is not a terminal, except for ``close()``'s one summary line, so logs stay clean.
Never used inside a real-time cycle.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``Progress(total, label)``; call ``update(done)`` as work advances and ``close(note)`` at the end."""

    def __init__(self, total: float, label: str, *, unit: str = "", stream: TextIO | None = None,
                 enabled: bool = True) -> None:
        self.total = max(float(total), 1e-12)
        self.label = label
        self.unit = unit
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and self.stream.isatty()
        self._last = 0.0
        self._t0 = time.perf_counter()

    def update(self, done: float) -> None:
        if not self.tty:
            return
        now = time.perf_counter()
        if now - self._last < 0.1 and done < self.total:
            return
        self._last = now
        frac = min(done / self.total, 1.0)
        bar = "#" * int(frac * 30)
        eta = eta_text(now - self._t0, done, self.total)
        self.stream.write(f"\r{self.label:<18} [{bar:<30}] {frac:6.1%} {done:8.2f}/{self.total:g}{self.unit}"
                          f"  ETA {eta}")
        self.stream.flush()

    def close(self, note: str = "") -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self._t0
        end = f"\r{self.label:<18} done in {elapsed:6.2f} s {note}"
        self.stream.write(end + "\n")
        self.stream.flush()


def eta_text(elapsed_s: float, done: float, total: float) -> str:
    """The time left at the average rate so far, as ``m:ss`` (``h:mm:ss`` past an hour; ``--:--`` before
    any work is done)."""
    if done <= 0.0:
        return "--:--"
    left = max(0.0, elapsed_s * (total - done) / done)
    minutes, seconds = divmod(round(left), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{seconds:02d}" if hours else f"{minutes}:{seconds:02d}"
