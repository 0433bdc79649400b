"""Operator keys for ``exort run`` on a terminal: pause/resume, stop, e-stop, reset.

==========  =========================================================================
``p``       pause when RUNNING, resume otherwise (PAUSED, HOLD, SAFE_OFF re-arms)
``s``       stop (category 2 by default: decelerate and hold)
``e``, space  e-stop
``r``       reset a latched ESTOP / FAULT (refused, with the cause, while it persists)
==========  =========================================================================

A background thread reads single keys from the terminal in cbreak mode (no echo, no line buffering;
Ctrl-C still raises SIGINT) and queues the events with ``SafetySupervisor.request``. The terminal mode
is restored by ``close``. Without a terminal on stdin nothing is started. The outcome of each key is
in the event log (and hence the live display and the summary).
"""

from __future__ import annotations

import contextlib
import os
import select
import sys
from typing import Any, TextIO

from exort.operator_io.service_thread import ServiceThread
from exort.operator_io.session_controls import SessionControls
from safety.state import Event, RunState

KEYS_HELP = "keys: p pause/resume, s stop, e/space e-stop, r reset, Ctrl-C stop and exit"


class KeyboardControl:
    """Reads operator keys for ``supervisor`` while started (see the module docstring)."""

    def __init__(self, supervisor: SessionControls, stream: TextIO | None = None) -> None:
        self.supervisor = supervisor
        self.stream = stream or sys.stdin
        self._worker = ServiceThread("exort-keys")
        self._saved: Any = None

    @property
    def available(self) -> bool:
        """True when the stream is a terminal."""
        try:
            return self.stream.isatty()
        except (AttributeError, ValueError):
            return False

    def start(self) -> bool:
        """Put the terminal in cbreak mode and start reading; False (nothing started) without a terminal."""
        if not self.available:
            return False
        import termios
        import tty

        fd = self.stream.fileno()
        self._saved = termios.tcgetattr(fd)
        tty.setcbreak(fd)
        self._worker.start(self._run, fd)
        return True

    def close(self) -> None:
        """Stop reading and restore the terminal. Idempotent."""
        self._worker.halt(timeout_s=1.0)
        if self._saved is not None:
            import termios

            with contextlib.suppress(termios.error, ValueError, OSError):
                termios.tcsetattr(self.stream.fileno(), termios.TCSADRAIN, self._saved)
            self._saved = None

    def event_for(self, key: str) -> Event | None:
        """The event a key asks for in the current state (None: not an operator key)."""
        if key == "p":
            return Event.PAUSE if self.supervisor.state is RunState.RUNNING else Event.RESUME
        return {"s": Event.STOP, "e": Event.ESTOP, " ": Event.ESTOP, "r": Event.RESET}.get(key)

    def _run(self, fd: int) -> None:
        try:
            while not self._worker.stop.is_set():
                ready, _, _ = select.select([fd], [], [], 0.2)
                if not ready:
                    continue
                key = os.read(fd, 1).decode("utf-8", "replace").lower()
                if not key:
                    return  # end of input
                event = self.event_for(key)
                if event is not None:
                    self.supervisor.request(event, "keyboard", f"key {key!r}")
        except Exception as exc:  # a dead key reader is a fault of the session
            self.supervisor.background.store("keyboard", exc)
