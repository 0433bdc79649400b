"""``LiveDisplay``: the live status line of ``exort run`` (exercise, repetition, time, error, state).

Redrawn in place on a terminal (every ``interval_s``), printed as a line every 5 s otherwise. Called by
the control loop as its ``on_cycle`` hook, outside the timed phases: it formats one short string and
returns at once when its interval has not passed. Units on the line: s, degrees.
"""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING, TextIO

import numpy as np

if TYPE_CHECKING:
    from exort.loop.control_loop import ControlLoop
    from exort.trajectory.session import Session, SessionReference
    from safety.supervisor import SafetySupervisor


class LiveDisplay:
    """One status line for the session ``session`` run by ``loop`` against ``reference``."""

    def __init__(self, loop: ControlLoop, session: Session, reference: SessionReference,
                 supervisor: SafetySupervisor, stream: TextIO = sys.stderr, interval_s: float = 0.2) -> None:
        self.loop = loop
        self.session = session
        self.reference = reference
        self.supervisor = supervisor
        self.stream = stream
        self.tty = stream.isatty()
        self.interval = interval_s if self.tty else 5.0
        self._last = 0.0

    def line(self) -> str:
        loop, ref, sess = self.loop, self.reference, self.session
        ex = sess.exercises[ref.exercise]
        rep = "moving to start" if ref.repetition < 0 else f"rep {ref.repetition + 1}/{ex.repetitions}"
        rms = float(np.degrees(loop.totals.rms_e.max()))
        state = f" | {self.supervisor.state}" + (f" ({loop.cause})" if loop.cause else "")
        return (
            f"[{ref.exercise + 1}/{len(sess.exercises)}] {ex.name} — {rep} | "
            f"{loop.t:6.1f} s, {ref.remaining_s:6.1f} s left | RMS err {rms:5.2f}° (worst joint) | "
            f"overruns {loop.scheduler.stats.overruns}{state}"
        )

    def __call__(self, loop: ControlLoop) -> None:
        now = time.monotonic()
        if now - self._last < self.interval:
            return
        self._last = now
        if self.tty:
            self.stream.write("\r\033[K" + self.line())
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
