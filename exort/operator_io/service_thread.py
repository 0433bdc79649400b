"""``ServiceThread``: the daemon thread behind an operator input (the keys, the control socket).

It runs its target until ``stop`` is set; ``halt`` sets it and waits a bounded time for the thread. Never
used by the control loop's thread beyond ``halt`` at the end of a session.
"""

from __future__ import annotations

import threading
from collections.abc import Callable


class ServiceThread:
    """One named daemon thread at a time, with the event that asks it to stop.

    Attributes:
        stop: set to ask the target to return (it polls ``stop.is_set()``).
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, target: Callable[..., object], *args: object) -> None:
        """Clear ``stop`` and run ``target(*args)`` in a new daemon thread."""
        self.stop.clear()
        self._thread = threading.Thread(target=target, args=args, name=self.name, daemon=True)
        self._thread.start()

    def halt(self, timeout_s: float) -> None:
        """Set ``stop`` and wait up to ``timeout_s`` [s] for the thread to end. Idempotent."""
        self.stop.set()
        if self._thread is not None:
            self._thread.join(timeout=timeout_s)
            self._thread = None
