"""The CAN master's side of the bus, shared by its services: sending, the counters and the event log.

``BusLink`` holds the python-can bus, the per-cycle counters (``BusCycleStats``), the controller's state
(``BusMonitor``) and the drive events. ``send`` never raises: a failed send is counted, may move the
controller to BUS_OFF and returns False. Real-time safe: on success a send allocates nothing of its own,
and an event is appended only on a change.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import can

from drivers.can_motor.bus_state import BusMonitor, BusState
from drivers.can_motor.timebase import TimeBase


@dataclass(frozen=True, slots=True)
class DriveEvent:
    """Something a drive or the bus did (EMCY, heartbeat lost or back, reboot, bus state)."""

    t: float  # on the master's time base (``BusLink.time``) [s]
    node: int  # 0: the bus
    kind: str  # "emcy", "emcy_reset", "heartbeat_lost", "heartbeat_back", "rebooted", "bus", "estop",
    # "enable_failed", "deactivate_failed", "not_following"
    text: str


@dataclass
class BusCycleStats:
    """The CAN master's per-cycle bus counters (frames missed, late, malformed, failed sends and receives)."""

    cycles: int = 0
    missed_tpdos: int = 0  # TPDOs absent at the deadline
    missed_cycles: int = 0  # cycles with at least one TPDO absent
    late_tpdos: int = 0  # TPDOs stamped after their deadline (discarded)
    malformed: int = 0  # wrong DLC
    unknown: int = 0  # a COB-ID nobody listens to
    error_frames: int = 0
    send_failures: int = 0
    receive_failures: int = 0  # receives that raised (the interface down or gone)
    max_wait_s: float = 0.0  # longest SYNC → last on-time TPDO, by the bus's stamps
    late_syncs: int = 0  # the kernel's SYNCs that came while the previous cycle still waited (bus.sync: kernel)
    missed_syncs: int = 0  # cycles without the kernel's SYNC within two periods (bus.sync: kernel)


class BusLink:
    """The bus (None until opened), its counters, the controller's state and the event log.

    Args:
        bus: an open bus, or None (``bringup`` opens one from the config).
        source: the deploy config's file, to prefix error texts with (may be empty).
        timebase: the master's time (the host's monotonic clock, or a simulated one).
    """

    def __init__(self, bus: can.BusABC | None, source: str, timebase: TimeBase) -> None:
        self.bus = bus
        self.time = timebase
        self.stats = BusCycleStats()
        self.monitor = BusMonitor()
        self.events: deque[DriveEvent] = deque(maxlen=512)
        self.where = f"{source}: " if source else ""

    def event(self, t: float, node: int, kind: str, text: str) -> None:
        self.events.append(DriveEvent(t, node, kind, text))

    def last_emcy_text(self, node: int) -> str | None:
        """The text of node's latest "emcy" event, if any."""
        for e in reversed(self.events):
            if e.node == node and e.kind == "emcy":
                return e.text
        return None

    def send(self, msg: can.Message) -> bool:
        """Send one frame; False (counted, and BUS_OFF after repeated failures) when the bus refused it."""
        assert self.bus is not None
        try:
            self.bus.send(msg)
        except can.CanError:
            self.stats.send_failures += 1
            before = self.monitor.state
            self.monitor.on_send(False)
            if self.monitor.state is not before:
                self.event(self.time.now(), 0, "bus", "CAN sends failing: BUS_OFF")
            return False
        self.monitor.on_send(True)
        return True

    def on_error_frame(self, msg: can.Message, now: float) -> None:
        self.stats.error_frames += 1
        before = self.monitor.state
        after = self.monitor.on_error_frame(msg.arbitration_id, msg.data)
        if after is not before:
            self.event(now, 0, "bus", f"CAN controller {before.name} -> {after.name}")

    def receive_failed(self, exc: can.CanError) -> None:
        """A receive raised: the interface is down or gone. The bus monitor takes the controller to be bus-off
        (COMM_LOST on every joint from this cycle's state on), with one "bus" event per loss."""
        self.stats.receive_failures += 1
        before = self.monitor.state
        self.monitor.on_receive_failed()
        if before is not BusState.BUS_OFF:
            self.event(self.time.now(), 0, "bus", f"CAN receive failed ({exc}): {before.name} -> BUS_OFF")

    def frames_received(self) -> None:
        """Fresh TPDOs came in: a bus-off inferred from failed sends alone is over."""
        if self.monitor.on_frames_received():
            self.event(self.time.now(), 0, "bus", f"TPDOs received again: BUS_OFF -> {self.monitor.state.name}")

    @property
    def bus_off(self) -> bool:
        return self.monitor.state is BusState.BUS_OFF
