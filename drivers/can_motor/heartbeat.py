"""The CAN master's node watch: drive heartbeats (consumer), EMCY, the CAN e-stop frame, and the master's
own heartbeat (producer).

Each drive's heartbeat and EMCY frames update its ``NodeWatch``; ``flag`` turns the watches into the
joints' COMM_LOST and DRIVE_FAULT bits once a cycle. The master's heartbeat (the drives consume it, 0x1016,
and react by 0x6007 when it stops) is sent by a small keeper thread while the interface is not active, and
by the cyclic exchange itself (``beat_if_due``) while active, so that a hung control loop stops it and the
drives stop themselves; on a simulated time base the keeper is no thread but a party of that clock.
Times: the master's time base [s] (``timebase``). Real-time rules: the frame handlers and ``flag``
allocate only an event on a change and never raise; the keeper thread is started and stopped outside the
cyclic path.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import can

from drivers.can_motor import emcy
from drivers.can_motor import objects as ob
from drivers.can_motor.config import DeployConfig
from drivers.can_motor.link import BusLink
from drivers.can_motor.objects import NmtState
from drivers.can_motor.timebase import SimulatedTime, TimeBase
from hal.types import JointStatus

#: a handler of one received frame, given the frame and the time base's time of its receipt
Handler = Callable[[can.Message, float], None]

_COMM_LOST, _DRIVE_FAULT = int(JointStatus.COMM_LOST), int(JointStatus.DRIVE_FAULT)
_OPERATIONAL = int(NmtState.OPERATIONAL)


@dataclass
class NodeWatch:
    """What the master knows of one drive's NMT side."""

    last_heartbeat: float = 0.0
    nmt: int = -1
    lost: bool = False
    started: bool = False  # bring-up's NMT start is done: a boot-up message from now on is a reboot
    rebooted: bool = False  # latched until the next configure()
    emcy_active: int = 0  # the last EMCY error code, 0 once a reset says every error is repaired
    booted: threading.Event = field(default_factory=threading.Event)


class NodeWatcher:
    """Heartbeat consumer and producer, EMCY and e-stop for the drives of ``config``.

    ``handlers`` maps every acyclic COB-ID the master expects to its handler (frames the master sends
    itself, and SDO responses, which canopen handles in bring-up, map to a handler that ignores them).
    """

    def __init__(self, config: DeployConfig, link: BusLink, on_estop: Callable[[bool], None] | None,
                 timebase: TimeBase) -> None:
        self.config = config
        self.time = timebase
        self.link = link
        self.on_estop = on_estop
        self.estop_pressed = False
        self.watch = [NodeWatch() for _ in config.drives]
        self.timeout_s = [d.heartbeat_timeout_ms / 1000.0 for d in config.drives]
        self.period_s = config.master.heartbeat_ms / 1000.0
        self._beat = can.Message(arbitration_id=ob.heartbeat_cob(config.master.node_id),
                                 data=bytearray((_OPERATIONAL,)), is_extended_id=False)
        self._next_beat = 0.0
        self._keeper: threading.Thread | _SimulatedKeeper | None = None
        self._keeper_stop = threading.Event()
        self.handlers = self._handlers()

    def _handlers(self) -> dict[int, Handler]:
        handlers: dict[int, Handler] = {}
        for i, d in enumerate(self.config.drives):
            handlers[ob.heartbeat_cob(d.node_id)] = self._heartbeat_handler(i)
            handlers[ob.emcy_cob(d.node_id)] = self._emcy_handler(i)
            handlers[ob.sdo_tx_cob(d.node_id)] = _ignore
        handlers[ob.NMT_COB] = _ignore
        handlers[ob.SYNC_COB] = _ignore
        handlers[ob.heartbeat_cob(self.config.master.node_id)] = _ignore
        if self.config.estop is not None:
            handlers[self.config.estop.cob_id] = self._on_estop_frame
        return handlers

    # ---- frame handlers ------------------------------------------------------------------------------------
    def _heartbeat_handler(self, i: int) -> Handler:
        watch = self.watch[i]
        node = self.config.drives[i].node_id

        def on_heartbeat(msg: can.Message, now: float) -> None:
            if len(msg.data) != 1:
                self.link.stats.malformed += 1
                return
            state = msg.data[0] & 0x7F
            if state == NmtState.BOOT_UP:
                if watch.started:
                    watch.rebooted = True
                    self.link.event(now, node, "rebooted", f"node {node} sent a boot-up message")
                watch.booted.set()
            if watch.lost:
                watch.lost = False
                self.link.event(now, node, "heartbeat_back", f"node {node}: heartbeat back")
            watch.nmt = state
            watch.last_heartbeat = now

        return on_heartbeat

    def _emcy_handler(self, i: int) -> Handler:
        watch = self.watch[i]
        node = self.config.drives[i].node_id

        def on_emcy(msg: can.Message, now: float) -> None:
            event = emcy.decode_emcy(node, msg.data, msg.timestamp)
            if event is None:
                self.link.stats.malformed += 1
                return
            if event.all_clear:
                watch.emcy_active = 0
                self.link.event(now, node, "emcy_reset", str(event))
            elif event.is_reset:  # one error repaired, the error register shows others: still a fault
                watch.emcy_active = watch.emcy_active or emcy.GENERIC_ERROR
                self.link.event(now, node, "emcy_reset", f"{event}; errors remain")
            else:
                watch.emcy_active = event.code
                self.link.event(now, node, "emcy", str(event))

        return on_emcy

    def _on_estop_frame(self, msg: can.Message, now: float) -> None:
        assert self.config.estop is not None
        pressed = bytes(msg.data) == self.config.estop.payload
        if pressed != self.estop_pressed:
            self.estop_pressed = pressed
            self.link.event(now, 0, "estop", "CAN e-stop " + ("pressed" if pressed else "released"))
            if self.on_estop is not None:
                self.on_estop(pressed)

    # ---- per cycle -------------------------------------------------------------------------------------------
    def flag(self, flags: list[int], now: float) -> None:
        """Add each joint's COMM_LOST (heartbeat lost for its timeout, not OPERATIONAL, rebooted, or the
        controller bus-off) and DRIVE_FAULT (an EMCY not yet reset) bits to ``flags``."""
        bus_off = self.link.bus_off
        timeout = self.timeout_s
        for i, w in enumerate(self.watch):
            f = flags[i]
            if w.last_heartbeat and not w.lost and now - w.last_heartbeat > timeout[i]:
                w.lost = True
                node = self.config.drives[i].node_id
                self.link.event(now, node, "heartbeat_lost",
                                f"node {node}: no heartbeat for {timeout[i] * 1000:.0f} ms")
            if w.lost or bus_off or w.rebooted or w.nmt != _OPERATIONAL:
                f |= _COMM_LOST
            if w.emcy_active:
                f |= _DRIVE_FAULT
            flags[i] = f

    def persisting(self) -> list[str]:
        """Each drive that rebooted since bring-up, named for the operator."""
        return [f"{d.label} rebooted: it runs its power-on defaults; re-run configure (restart the session)"
                for d, w in zip(self.config.drives, self.watch, strict=True) if w.rebooted]

    # ---- the master's heartbeat ------------------------------------------------------------------------------
    def beat_if_due(self, now: float) -> None:
        """The cyclic path's heartbeat: sent when due and no keeper thread runs."""
        if self._keeper is None and self.period_s > 0 and now >= self._next_beat:
            self.link.send(self._beat)
            self._next_beat = now + self.period_s

    def beat_at_next_cycle(self) -> None:
        self._next_beat = 0.0

    def start_keeper(self) -> None:
        """Send the master's heartbeat now and then from a thread (on a simulated time base: at its instants)
        every period, until ``stop_keeper``."""
        if self._keeper is not None or self.period_s <= 0:
            return
        if isinstance(self.time, SimulatedTime):
            self._keeper = _SimulatedKeeper(self)
            self.time.join(self._keeper)
            self._keeper.run()
            return
        self._keeper_stop.clear()

        def keep() -> None:
            while not self._keeper_stop.wait(self.period_s):
                self.link.send(self._beat)

        self.link.send(self._beat)
        self._keeper = threading.Thread(target=keep, name="exort-can-heartbeat", daemon=True)
        self._keeper.start()

    def stop_keeper(self) -> None:
        if isinstance(self._keeper, _SimulatedKeeper):
            assert isinstance(self.time, SimulatedTime)
            self.time.leave(self._keeper)
        elif self._keeper is not None:
            self._keeper_stop.set()
            self._keeper.join(timeout=1.0)
        self._keeper = None


class _SimulatedKeeper:
    """The keeper on a simulated time base: the master's heartbeat at every period's instant."""

    def __init__(self, watcher: NodeWatcher) -> None:
        self.watcher = watcher
        self.next_beat = watcher.time.now()

    def due(self) -> float:
        return self.next_beat

    def run(self) -> None:
        w = self.watcher
        w.link.send(w._beat)
        self.next_beat = w.time.now() + w.period_s


def _ignore(msg: can.Message, now: float) -> None:
    return None
