"""A minimal terminal progress bar for long lockstep work (stderr, redrawn at most 10 times a second).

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
        self.stream.write(f"\r{self.label:<18} [{bar:<30}] {frac:6.1%} {done:8.2f}/{self.total:g}{self.unit}")
        self.stream.flush()

    def close(self, note: str = "") -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self._t0
        end = f"\r{self.label:<18} done in {elapsed:6.2f} s {note}"
        self.stream.write(end + "\n")
        self.stream.flush()
