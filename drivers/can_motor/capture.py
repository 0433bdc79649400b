"""Capture every frame on a bus to a file with python-can's writers (``--can-log FILE``).

The capture is a separate listener on the same channel (its own ``can.Bus`` and ``can.Notifier``
thread), so the real-time path does no file I/O. On SocketCAN and python-can's ``virtual`` interface a
second bus instance receives the frames that every other instance sends, so the file holds both
directions; the frames whose COB-IDs the master itself sends (``transmitted``: NMT, SYNC, RPDOs, SDO
requests, its heartbeat) are written as transmitted ("T" / "Tx"), every other frame as received.
``stop()`` takes in the frames still queued on the capture's bus before it closes the file, so a
capture stopped right after the last frame was sent holds it. Formats: ``.asc`` (Vector ASCII),
``.blf`` (Vector binary) and ``.log`` (can-utils candump), readable by standard tools.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from types import TracebackType

import can

from drivers.can_motor.config import BusConfig

FORMATS = (".asc", ".blf", ".log")


class _Direction(can.Listener):
    """Marks each frame's direction by its COB-ID, then hands it to the writer (which it never stops)."""

    def __init__(self, writer: can.Listener, transmitted: frozenset[int]) -> None:
        self.writer = writer
        self.transmitted = transmitted

    def on_message_received(self, msg: can.Message) -> None:
        msg.is_rx = msg.is_error_frame or msg.arbitration_id not in self.transmitted
        self.writer.on_message_received(msg)

    def stop(self) -> None:
        return None


class CanCapture:
    """Write every frame seen on ``bus_config``'s channel to ``path`` until ``stop()``; frames with a COB-ID
    in ``transmitted`` are marked as sent by this node."""

    def __init__(self, bus_config: BusConfig, path: str | Path, transmitted: Iterable[int] = ()) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() not in FORMATS:
            raise ValueError(f"--can-log {self.path}: the format must be one of {', '.join(FORMATS)}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.bus = can.Bus(interface=bus_config.interface, channel=bus_config.channel, bitrate=bus_config.bitrate)
        self.writer = can.Logger(str(self.path))
        self._direction = _Direction(self.writer, frozenset(transmitted))
        # the receive timeout only bounds how long stop() takes; frames wake the thread at once
        self.notifier: can.Notifier | None = can.Notifier(self.bus, [self._direction], timeout=0.25)

    def stop(self) -> None:
        """Write the frames still queued, flush and close the file and the bus. Idempotent."""
        if self.notifier is None:
            return
        self.notifier.stop()
        self.notifier = None
        try:
            while (msg := self.bus.recv(0.0)) is not None:
                self._direction.on_message_received(msg)
        finally:
            try:
                self.writer.stop()
            finally:
                self.bus.shutdown()

    def __enter__(self) -> CanCapture:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()
