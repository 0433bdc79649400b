"""The master's bus in emulator tests: a python-can bus on the emulator's channel that pumps the emulator.

``DriveEmulator.master_bus()`` returns one when the emulator runs without its thread, so that the drives
answer a SYNC before ``send`` returns, as hardware does, and, on a simulated time base, a receive lets
simulated time pass instead of waiting on the host's clock. Times: the time base's [s]. Test and tool
code: never in a real drive's path.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import can

from drivers.can_motor.emulator.bus import IDLE_WAKE_S
from drivers.can_motor.timebase import SimulatedTime

if TYPE_CHECKING:
    from drivers.can_motor.emulator.bus import DriveEmulator


class PumpingBus(can.BusABC):
    """A python-can bus on the emulator's channel that calls ``emulator.pump()`` after every send.

    On a simulated time base a receive that finds no frame lets simulated time pass instead of waiting on
    the host's clock: the clock advances, running the emulator's timers at their instants, until a frame
    comes in or the timeout has passed in simulated time (``None``: at most ``IDLE_WAKE_S``). Frames are
    then stamped with the simulated time of their receipt, as an adapter stamps on its own clock.
    """

    def __init__(self, emulator: DriveEmulator) -> None:
        cfg = emulator.bus_config
        self._emulator = emulator
        self._time = emulator.time
        self._inner = can.Bus(interface=cfg.interface, channel=cfg.channel, bitrate=cfg.bitrate)
        self._held: can.Message | None = None
        self.channel_info = f"{self._inner.channel_info}, pumping the emulated drives"
        super().__init__(channel=cfg.channel)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._inner.send(msg, timeout)
        self._emulator.pump()

    def recv(self, timeout: float | None = None) -> can.Message | None:
        return self._recv_internal(timeout)[0]

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not isinstance(self._time, SimulatedTime):
            return self._inner.recv(timeout), False
        if not self._arrived() and timeout != 0.0:
            self._time.advance(IDLE_WAKE_S if timeout is None else timeout, until=self._arrived)
        msg, self._held = self._held, None
        if msg is not None:
            msg.timestamp = self._time.now()
        return msg, False

    def _arrived(self) -> bool:
        if self._held is None:
            self._held = self._inner.recv(0.0)
        return self._held is not None

    def shutdown(self) -> None:
        self._inner.shutdown()
        super().shutdown()
