"""The emulated drives' transmit path: frames to the bus, with the injected bus faults applied.

A silent or bus-off drive sends nothing (``offline``); a drive with ``drop_tpdo`` drops its TPDOs for a
number of SYNCs, one with ``delay_tpdo`` sends them after a delay (a heap of due frames that the
emulator's timers send). A full transmit queue drops the frame, as a real controller would, and counts it.
Runs on the emulator's thread, under its lock.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import can

from drivers.can_motor.emulator.drive import EmulatedDrive
from drivers.can_motor.emulator.faults import Fault


@dataclass
class Counters:
    """Frames seen by the emulator."""

    received: int = 0
    sent: int = 0
    syncs: int = 0
    malformed: int = 0  # wrong DLC or content
    unknown: int = 0  # a COB-ID no emulated node listens to
    dropped_tpdos: int = 0
    delayed_tpdos: int = 0
    send_failures: int = 0


@dataclass(order=True)
class _Delayed:
    due: float
    cob_id: int = field(compare=False)
    data: bytes = field(compare=False)


def offline(drive: EmulatedDrive) -> bool:
    """The drive sends and receives nothing (silent or bus-off)."""
    return Fault.SILENT in drive.injected or Fault.BUS_OFF in drive.injected


class FrameSender:
    """Sends the drives' frames on ``bus`` (None: not connected, frames are dropped) and counts them."""

    def __init__(self, counters: Counters) -> None:
        self.bus: can.BusABC | None = None
        self.counters = counters
        self._delayed: list[_Delayed] = []

    def next_delayed(self) -> float | None:
        """When the next delayed TPDO is due (monotonic [s]), if any."""
        return self._delayed[0].due if self._delayed else None

    def send_delayed(self, now: float) -> None:
        """Send every delayed TPDO due by ``now``."""
        while self._delayed and self._delayed[0].due <= now:
            item = heapq.heappop(self._delayed)
            self.raw_send(item.cob_id, item.data)

    def send_tpdos(self, drive: EmulatedDrive, frames: list[tuple[int, bytes]], now: float) -> None:
        if Fault.DROP_TPDO in drive.injected:
            left = drive.injected[Fault.DROP_TPDO]
            self.counters.dropped_tpdos += len(frames)
            if left == 1:
                drive.clear(Fault.DROP_TPDO)
            elif left > 1:
                drive.injected[Fault.DROP_TPDO] = left - 1
            return
        if Fault.DELAY_TPDO in drive.injected:
            for cob, data in frames:
                heapq.heappush(self._delayed, _Delayed(now + drive.injected[Fault.DELAY_TPDO], cob, data))
            self.counters.delayed_tpdos += len(frames)
            return
        self.send_all(drive, frames)

    def flush(self, drive: EmulatedDrive) -> None:
        """Send the frames the drive produced inside a state change."""
        if drive.pending_frames:
            frames, drive.pending_frames = drive.pending_frames, []
            self.send_all(drive, frames)

    def send_all(self, drive: EmulatedDrive, frames: list[tuple[int, bytes]], force: bool = False) -> None:
        if offline(drive) and not force:
            return
        for cob, data in frames:
            self.raw_send(cob, data)

    def raw_send(self, cob_id: int, data: bytes) -> None:
        if self.bus is None:
            return
        try:
            self.bus.send(can.Message(arbitration_id=cob_id, data=data, is_extended_id=False))
            self.counters.sent += 1
        except can.CanError:  # a full transmit queue drops the frame, as a real controller would
            self.counters.send_failures += 1
