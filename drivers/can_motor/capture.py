"""Capture every frame on a bus to a file with python-can's writers (``--can-log FILE``).

The capture is a separate listener on the same channel (its own ``can.Bus`` and ``can.Notifier``
thread), so the real-time path does no file I/O. On SocketCAN and python-can's ``virtual`` interface a
second bus instance receives the frames that every other instance sends, so the file holds both
directions. Formats: ``.asc`` (Vector ASCII), ``.blf`` (Vector binary) and ``.log`` (can-utils
candump), readable by standard tools.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType

import can

from drivers.can_motor.config import BusConfig

FORMATS = (".asc", ".blf", ".log")


class CanCapture:
    """Write every frame seen on ``bus_config``'s channel to ``path`` until ``stop()``."""

    def __init__(self, bus_config: BusConfig, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() not in FORMATS:
            raise ValueError(f"--can-log {self.path}: the format must be one of {', '.join(FORMATS)}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.bus = can.Bus(interface=bus_config.interface, channel=bus_config.channel, bitrate=bus_config.bitrate)
        self.writer = can.Logger(str(self.path))
        # the receive timeout only bounds how long stop() takes; frames wake the thread at once
        self.notifier = can.Notifier(self.bus, [self.writer], timeout=0.25)

    def stop(self) -> None:
        """Flush and close the file and the bus. Idempotent."""
        if self.notifier is None:
            return
        self.notifier.stop()
        self.writer.stop()
        self.bus.shutdown()
        self.notifier = None  # type: ignore[assignment]

    def __enter__(self) -> CanCapture:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()
