"""N emulated CiA-402 drives on one python-can bus, moving the simulated plant of ``drivers.sim_backend``.

One thread receives every frame, dispatches it to the drives (NMT, SYNC, RPDOs, SDO requests, the
master's heartbeat), runs the timers (heartbeat producers and consumers, delayed TPDOs) and advances the
plant; between frames it sleeps until the next timer is due, at most ``IDLE_WAKE_S``. Calls from other
threads (``inject``, ``clear``, ``power_cycle``) run under the same lock, so the drives' state changes one
event at a time. Without the thread (``start(thread=False)``) the owner hands the frames over with
``pump()``; ``master_bus()`` is a bus that pumps the emulator on every frame the master sends, so the
drives answer a SYNC before ``send`` returns, as hardware does. Clocks: ``sync`` advances the plant by one
cycle period (0x1006, or ``period_s``) per SYNC, as soon as every mapped RPDO of the period is in (else
at the SYNC); ``wall`` follows the emulator's time, also while the master is silent. That time is the
host's monotonic clock, or a ``timebase.SimulatedTime`` shared with the master (lockstep: no thread, the
timers run when the clock is advanced, and the master's bus waits on it). At a SYNC each drive samples and
sends its TPDOs, then synchronous RPDO data takes effect; event-driven RPDOs (type 255) take effect on
receipt. Frames that do not parse are counted in ``counters`` and ignored; an exception in the thread is
stored in ``error`` and stops it. Times: the time base's [s].
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Literal

import can
import numpy as np

from drivers.can_motor import objects as ob
from drivers.can_motor.config import BusConfig
from drivers.can_motor.emulator.dictionary import Pdo
from drivers.can_motor.emulator.drive import EmulatedDrive
from drivers.can_motor.emulator.faults import Fault
from drivers.can_motor.emulator.frames import Counters, FrameSender, offline
from drivers.can_motor.emulator.plant_step import PlantStepper
from drivers.can_motor.objects import NmtCommand, NmtState
from drivers.can_motor.timebase import HOST_TIME, SimulatedTime, TimeBase
from drivers.sim_backend.plant import Plant
from hal.types import FloatArray

EmulatorClock = Literal["sync", "wall"]

#: the longest the thread sleeps with nothing due [s]: how soon ``stop()`` takes effect on a silent bus
IDLE_WAKE_S = 0.25


class DriveEmulator:
    """Emulated drives on a bus.

    Args:
        bus_config: where to connect (``can.Bus(interface, channel, bitrate)``).
        drives: the drives, drive i moving plant joint ``drive.joint``.
        plant: the simulated arm (shared by all drives).
        period_s: the cycle period [s] used by the ``sync`` clock until the master writes 0x1006.
        clock: ``"sync"`` or ``"wall"`` (see the module docstring).
        q0, dq0: the plant's initial state [rad], [rad/s].
        timebase: the time the timers and the ``wall`` clock run on (a simulated one: no thread).
    """

    def __init__(self, bus_config: BusConfig, drives: list[EmulatedDrive], plant: Plant, *, period_s: float,
                 clock: EmulatorClock = "sync", q0: FloatArray | None = None,
                 dq0: FloatArray | None = None, timebase: TimeBase = HOST_TIME) -> None:
        if clock not in ("sync", "wall"):
            raise ValueError(f"clock must be 'sync' or 'wall', not {clock!r}")
        self.time = timebase
        self.bus_config = bus_config
        self.drives = drives
        self.by_id = {d.id: d for d in drives}
        self.plant = plant
        self.period_s = period_s
        self.clock: EmulatorClock = clock
        self.counters = Counters()
        self.tx = FrameSender(self.counters)
        self.error: BaseException | None = None
        self.bus: can.BusABC | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()  # held while the drives' state changes (frames, timers, calls)
        self._due = 0.0  # monotonic time at which the timers next need to run
        self._rpdo_map: dict[int, tuple[EmulatedDrive, Pdo]] = {}
        self._rpdo_bit: dict[int, int] = {}  # RPDO COB-ID -> its bit in _rpdo_all
        self._rpdo_all = 0
        self._rpdo_seen = 0  # the RPDOs received since the last SYNC
        self._advanced = False  # the plant has already advanced over the current period (sync clock)
        self._next_heartbeat: dict[int, float] = {}
        self.stepper = PlantStepper(plant, drives, self.tx)
        self._first_sync: float | None = None
        self._first_sync_count = 0
        plant.reset(np.zeros(plant.n) if q0 is None else q0, np.zeros(plant.n) if dq0 is None else dq0)
        plant.set_brakes(True)
        self.measure()

    # ---- lifecycle ----------------------------------------------------------------------------------------
    def start(self, *, thread: bool = True) -> DriveEmulator:
        """Connect, send every drive's boot-up message and start the thread (``thread=False``: none; the
        frames are then handled by ``pump()``, e.g. through ``master_bus()``)."""
        if self._thread is not None or self.bus is not None:
            return self
        if thread and isinstance(self.time, SimulatedTime):
            raise ValueError("an emulator on a simulated time base runs without a thread (start(thread=False))")
        cfg = self.bus_config
        self.bus = self.tx.bus = can.Bus(interface=cfg.interface, channel=cfg.channel, bitrate=cfg.bitrate)
        now = self.time.now()
        self.stepper.wall_origin = now - self.plant.t
        self._due = now
        for d in self.drives:
            self.tx.send_all(d, [d.boot_up()])
            self._next_heartbeat[d.id] = now
        self._rebuild_rpdo_map()
        if thread:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="exort-drive-emulator", daemon=True)
            self._thread.start()
        elif isinstance(self.time, SimulatedTime):
            self.time.join(self)
        return self

    def stop(self) -> None:
        """Stop the thread and disconnect. Idempotent."""
        self._stop.set()
        if isinstance(self.time, SimulatedTime):
            self.time.leave(self)
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = self.tx.bus = None

    def __enter__(self) -> DriveEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ---- control from other threads ---------------------------------------------------------------------
    def call(self, fn: Callable[[], None], timeout: float = 2.0) -> None:
        """Run ``fn`` under the emulator's lock, between two frames (state changes stay one at a time)."""
        if self.error is not None:
            raise RuntimeError("the drive emulator stopped") from self.error
        if not self._lock.acquire(timeout=timeout):
            raise TimeoutError("the drive emulator's thread did not let the call run in time")
        try:
            fn()
            self._due = min(self._due, self.time.now())  # the call may have changed what is due
        finally:
            self._lock.release()

    def inject(self, node: int, fault: Fault | str, parameter: float = 0.0) -> None:
        """Inject ``fault`` into drive ``node`` (see ``Fault``); ``parameter`` is the number of SYNCs for
        ``drop_tpdo`` (0: for ever) and the delay [s] for ``delay_tpdo``."""
        f = Fault(fault)
        drive = self.by_id[node]

        def act() -> None:
            self.tx.send_all(drive, drive.inject(f, parameter), force=True)

        self.call(act)

    def clear(self, node: int, fault: Fault | str | None = None) -> None:
        """Remove an injected fault. A node coming back from bus-off sends EMCY 0x8140 (recovered from bus-off,
        error register bit 4: communication), then, its communication error being over, the error reset
        (CiA 301: EMCY code 0x0000), whose error register keeps only the bits of a drive fault still latched."""
        drive = self.by_id[node]
        f = None if fault is None else Fault(fault)

        def act() -> None:
            was_off = Fault.BUS_OFF in drive.injected
            drive.clear(f)
            if was_off and Fault.BUS_OFF not in drive.injected:
                from drivers.can_motor import emcy

                remaining = int(drive.values[(ob.ERROR_REGISTER, 0)]) if drive.fault_code else 0
                self.tx.send_all(drive, [drive.emcy_frame(emcy.RECOVERED_FROM_BUS_OFF, emcy.REG_COMMUNICATION),
                                       drive.emcy_frame(emcy.NO_ERROR, remaining)])

        self.call(act)

    def power_cycle(self, node: int) -> None:
        """Switch drive ``node`` off and on: defaults reloaded, boot-up sent."""
        drive = self.by_id[node]

        def act() -> None:
            drive.power_on_reset()
            self.tx.send_all(drive, [drive.boot_up()])
            self._rebuild_rpdo_map()

        self.call(act)

    @property
    def seconds_since_first_sync(self) -> float:
        """Time since the first SYNC on this emulator's clock [s]: on ``wall`` the monotonic clock's, on
        ``sync`` the arm's (one period per SYNC), so that a fault scheduled at a time after the first SYNC
        lands in the same cycle however slowly the master started (e.g. its process spawning workers
        between bring-up and activation)."""
        if self._first_sync is None:
            return 0.0
        if self.clock == "sync":
            return (self.counters.syncs - self._first_sync_count) * self._period()
        return self.time.now() - self._first_sync

    # ---- the thread ---------------------------------------------------------------------------------------
    def _run(self) -> None:
        assert self.bus is not None
        bus = self.bus
        lock = self._lock
        monotonic = self.time.now
        try:
            while not self._stop.is_set():
                wait = self._due - monotonic()
                # timers overdue (a plant behind the wall clock): still poll, so frames are never starved
                msg = bus.recv(min(wait, IDLE_WAKE_S) if wait > 0.0 else 0.0)
                with lock:
                    self._handle(msg)
        except BaseException as exc:  # stored for the owner: a stopped emulator is a test failure
            self.error = exc

    def _handle(self, msg: can.Message | None) -> None:
        """One frame (or none) and the timers due (the lock held)."""
        now = self.time.now()
        if msg is not None:
            self.counters.received += 1
            self._dispatch(msg, now)
        if now >= self._due:
            self._timers(now)
        self._due = self._next_due(now)

    def pump(self) -> None:
        """Without the thread: handle every frame received so far and the timers due, on the caller's
        thread. Heartbeats and timeouts then advance only as often as it is called."""
        if self._thread is not None:
            raise RuntimeError("pump() is for an emulator started with thread=False")
        bus = self.bus
        assert bus is not None, "start(thread=False) first"
        with self._lock:
            while (msg := bus.recv(0.0)) is not None:
                self._handle(msg)
            self._handle(None)

    def master_bus(self) -> can.BusABC:
        """The master's bus on this emulator's channel, pumping the emulator (started with ``thread=False``)
        after every frame it sends; the caller shuts it down. On a simulated time base its receive waits on
        that time (see ``pumping_bus.PumpingBus``)."""
        from drivers.can_motor.emulator.pumping_bus import PumpingBus

        return PumpingBus(self)

    # ---- a party of a simulated time base (timebase.Party) ------------------------------------------------
    def due(self) -> float:
        """When the timers next have work (inf when not connected)."""
        return self._due if self.bus is not None else math.inf

    def run(self) -> None:
        """The timers due now, and every frame received so far."""
        self.pump()

    def _next_due(self, now: float) -> float:
        """When the timers next have something to do (at most ``IDLE_WAKE_S`` from now)."""
        due = now + IDLE_WAKE_S
        delayed = self.tx.next_delayed()
        if delayed is not None:
            due = min(due, delayed)
        if self.clock == "wall":
            due = min(due, now + self.period_s)
        for d in self.drives:
            if offline(d):
                continue
            if d.heartbeat_period > 0:
                due = min(due, self._next_heartbeat.get(d.id, now))
            if d.consumer_time and d.master_seen:
                due = min(due, d.master_seen + d.consumer_time)
            timer = d.tpdo_out.next_due()
            if timer is not None and d.nmt is NmtState.OPERATIONAL:
                due = min(due, timer)
        return due

    def _timers(self, now: float) -> None:
        if self.clock == "wall":
            self.stepper.advance_to(now)
        self.tx.send_delayed(now)
        for d in self.drives:
            if offline(d):
                continue
            if d.heartbeat_period > 0 and now >= self._next_heartbeat.get(d.id, now):
                self._next_heartbeat[d.id] = now + d.heartbeat_period
                if d.nmt is not NmtState.BOOT_UP:
                    self.tx.send_all(d, [d.heartbeat()])
            self.tx.send_all(d, d.check_master(now))
            events = d.tpdo_out.on_time(now) if d.nmt is NmtState.OPERATIONAL else []
            if events:
                self.tx.send_tpdos(d, events, now)
            self.tx.flush(d)

    def _dispatch(self, msg: can.Message, now: float) -> None:
        if msg.is_error_frame or msg.is_extended_id:
            self.counters.unknown += 1
            return
        if msg.is_remote_frame:
            self._on_rtr(msg.arbitration_id, now)
            return
        cob = msg.arbitration_id
        data = msg.data
        if cob == ob.NMT_COB:
            self._on_nmt(data, now)
        elif cob == ob.SYNC_COB:
            if len(data) > 1:
                self.counters.malformed += 1
            else:
                self._on_sync(now)
        elif cob in self._rpdo_map:
            drive, pdo = self._rpdo_map[cob]
            if offline(drive):
                return
            if not drive.on_rpdo(pdo, data):
                self.counters.malformed += 1
            if self.clock == "wall":
                self.stepper.advance_to(now)
            else:
                self._rpdo_seen |= self._rpdo_bit[cob]
                if self._rpdo_seen == self._rpdo_all and not self._advanced:  # the period's torques are known
                    self.stepper.advance(self._period())
                    self._advanced = True
            self.tx.flush(drive)
        elif 0x601 <= cob <= 0x67F and cob - 0x600 in self.by_id:
            self._on_sdo(self.by_id[cob - 0x600], msg)
        elif 0x701 <= cob <= 0x77F:
            node = cob - 0x700
            for d in self.drives:
                if d.consumer_node == node and not offline(d):
                    d.on_master_heartbeat(now)
                    self.tx.flush(d)  # an EMCY error reset when the heartbeat is back after a loss
        else:
            self.counters.unknown += 1

    def _on_rtr(self, cob_id: int, now: float) -> None:
        """A remote request: the TPDO of that COB-ID from the OPERATIONAL drive that has it, if it allows RTR."""
        for d in self.drives:
            if not offline(d) and d.nmt is NmtState.OPERATIONAL:
                frames = d.tpdo_out.on_rtr(cob_id, now)
                if frames:
                    self.tx.send_tpdos(d, frames, now)
                    self.tx.flush(d)
                    return
        self.counters.unknown += 1

    def _on_nmt(self, data: bytearray, now: float) -> None:
        if len(data) != 2 or data[0] not in tuple(NmtCommand):
            self.counters.malformed += 1
            return
        command, node = data[0], data[1]
        for d in self.drives:
            if node in (0, d.id) and not offline(d):
                self.tx.send_all(d, d.on_nmt(command, now))
                self.tx.flush(d)  # the 0x6007 reaction's EMCY on leaving OPERATIONAL
                if command in (NmtCommand.RESET_NODE, NmtCommand.RESET_COMMUNICATION):
                    self._next_heartbeat[d.id] = now + d.heartbeat_period
        self._rebuild_rpdo_map()

    def _on_sdo(self, drive: EmulatedDrive, msg: can.Message) -> None:
        if offline(drive) or drive.nmt is NmtState.STOPPED:
            return
        if len(msg.data) != 8:
            self.counters.malformed += 1
            return
        try:
            drive.sdo.on_request(msg.arbitration_id, msg.data, msg.timestamp)
        except Exception:  # canopen's server raises while aborting a request it could not parse
            self.counters.malformed += 1
        if drive.comm_changed:
            drive.build_pdos()
            self._rebuild_rpdo_map()
        self.tx.flush(drive)

    def _on_sync(self, now: float) -> None:
        self.counters.syncs += 1
        if self._first_sync is None:
            self._first_sync = now
            self._first_sync_count = self.counters.syncs
        if self.clock == "sync":
            if not self._advanced:
                self.stepper.advance(self._period())
            self._advanced = False
            self._rpdo_seen = 0
        else:
            self.stepper.advance_to(now)
        self.measure()
        for d in self.drives:
            if offline(d) or d.nmt is not NmtState.OPERATIONAL:
                continue
            frames = d.on_sync(now) + d.tpdo_out.on_time(now)  # event-driven ones: a change shows at a SYNC
            self.tx.send_tpdos(d, frames, now)
            self.tx.flush(d)

    def _period(self) -> float:
        for d in self.drives:
            if d.sync_period > 0:
                return d.sync_period
        return self.period_s

    # ---- plant -----------------------------------------------------------------------------------------
    def measure(self) -> None:
        """Give every drive its joint's measured state."""
        self.stepper.measure()

    def send_message(self, can_id: int, data: bytes | bytearray) -> None:
        """The SDO servers' transmit path (canopen calls ``network.send_message``)."""
        drive = self.by_id.get(can_id - 0x580)
        if drive is None or not offline(drive):
            self.tx.raw_send(can_id, bytes(data))

    def _rebuild_rpdo_map(self) -> None:
        table: dict[int, tuple[EmulatedDrive, Pdo]] = {}
        for d in self.drives:
            for pdo in d.rpdos:
                if pdo.valid:
                    table[pdo.cob_id] = (d, pdo)
        self._rpdo_map = table
        self._rpdo_bit = {cob: 1 << k for k, cob in enumerate(table)}
        self._rpdo_all = (1 << len(table)) - 1
        self._rpdo_seen = 0
