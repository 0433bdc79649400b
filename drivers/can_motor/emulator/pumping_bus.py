"""The master's bus in emulator tests: a python-can bus on the emulator's channel that pumps the emulator.

``DriveEmulator.master_bus()`` returns one when the emulator runs without its thread, so that the drives
answer a SYNC before ``send`` returns, as hardware does, and, on a simulated time base, a receive lets
simulated time pass instead of waiting on the host's clock. Times: the time base's [s]. Test and tool
code: never in a real drive's path.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import can
from can.broadcastmanager import CyclicSendTaskABC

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
        self._sim_time = self._time if isinstance(self._time, SimulatedTime) else None  # None on the host clock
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
        clock = self._sim_time
        if clock is None:
            return self._inner.recv(timeout), False
        if not self._arrived() and timeout != 0.0:
            clock.advance(IDLE_WAKE_S if timeout is None else timeout, until=self._arrived)
        msg, self._held = self._held, None
        if msg is not None:
            msg.timestamp = self._time.now()
        return msg, False

    def _arrived(self) -> bool:
        if self._held is None:
            self._held = self._inner.recv(0.0)
        return self._held is not None

    def _send_periodic_internal(self, msgs: can.Message | Sequence[can.Message], period: float,
                                duration: float | None = None, autostart: bool = True,
                                modifier_callback: Callable[[can.Message], None] | None = None) -> CyclicSendTaskABC:
        """On a simulated time base, a periodic task on that clock (``SimulatedPeriodicTask``), as the kernel's
        broadcast manager sends on its own timer; else python-can's thread-based task."""
        if self._sim_time is None:
            return super()._send_periodic_internal(msgs, period, duration, autostart, modifier_callback)
        return SimulatedPeriodicTask(self, msgs, period)

    def shutdown(self) -> None:
        self._inner.shutdown()
        super().shutdown()


class SimulatedPeriodicTask(CyclicSendTaskABC):
    """A frame every ``period`` on the simulated clock, sent from a bus instance of its own (the kernel's, so
    that the master's bus receives it as SocketCAN loops a BCM frame back), then the emulator pumped.
    A party of the clock from the first period on; ``stop`` leaves it."""

    def __init__(self, bus: PumpingBus, msgs: can.Message | Sequence[can.Message], period: float) -> None:
        super().__init__(msgs, period)
        cfg = bus._emulator.bus_config
        self._kernel = can.Bus(interface=cfg.interface, channel=cfg.channel, bitrate=cfg.bitrate)
        self._bus = bus
        self._time = bus._time
        assert isinstance(self._time, SimulatedTime)
        self._next = self._time.now() + period
        self._time.join(self)

    def due(self) -> float:
        return self._next

    def run(self) -> None:
        for msg in self.messages:
            self._kernel.send(msg)
        self._bus._emulator.pump()
        self._next += self.period

    def stop(self) -> None:
        assert isinstance(self._time, SimulatedTime)
        self._time.leave(self)
        self._kernel.shutdown()
