"""The CAN master's cyclic exchange: SYNC, the drives' TPDOs into one process image, the RPDOs out.

Units: the process image, the targets and the RPDOs are in drive units (counts, counts/s, ‰ of rated
torque); ``joint_state`` and ``targets_from`` convert with ``units`` to and from SI (rad, rad/s, N·m).
Times: on the master's time base (``timebase``: the host's monotonic clock, or the simulated one shared
with emulated drives, on which each cycle begins one period after the last); a TPDO is judged by the time
the master received it, never by the adapter's stamp, whose clock is the adapter's own. Real-time rules:
single-threaded (the control thread receives from the bus itself), precompiled ``struct`` formats into
preallocated buffers, no exception out of a cycle: a failed receive or send is counted and reported as a
status (COMM_LOST / a False return).
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import can
import numpy as np

from drivers.can_motor import objects as ob
from drivers.can_motor import units as conv
from drivers.can_motor.config import DeployConfig
from drivers.can_motor.heartbeat import Handler
from drivers.can_motor.link import BusLink
from drivers.can_motor.objects import OperatingMode
from drivers.can_motor.timebase import SimulatedTime, TimeBase
from hal.types import JointState, JointStatus

Clock = Literal["wall", "lockstep"]

_STALE = int(JointStatus.STALE)


@dataclass(slots=True)
class _Tpdo:
    start: int  # its bytes in the process image: [start, end)
    end: int
    bit: int
    joint: int


@dataclass(slots=True)
class Rpdo:
    """One RPDO: its frame, packed in place each cycle with its precompiled format."""

    message: can.Message
    codec: struct.Struct
    pick: Callable[[list[int]], tuple[int, ...]]  # its values from [controlwords..., targets..., 0]


def _single(k: int) -> Callable[[list[int]], tuple[int, ...]]:
    """An RPDO that maps one object: its value from the cycle's list, as a 1-tuple (as ``itemgetter`` of
    several items gives)."""
    return lambda words: (words[k],)


class CyclicExchange:
    """The process image and the precompiled formats of the cyclic path, and the exchange itself.

    Every TPDO's payload is copied on receipt into its slice of one bytearray, the process image, which
    ``decode()`` unpacks with a single precompiled ``struct`` (the TPDO formats back to back); each object
    is then picked out of the decoded values by a precomputed index per drive (an object a drive does not
    map reads 0). Each RPDO packs with its own precompiled ``struct`` from one list per cycle,
    [controlwords..., targets..., 0], picked by a precomputed ``itemgetter``.

    Args:
        config: the deploy configuration.
        link: the bus and its counters.
        handlers: the acyclic frames' handlers by COB-ID (``NodeWatcher.handlers``).
        beat: called with the time before each SYNC (the master's heartbeat when due).
        deadline_s: how long after the SYNC the TPDOs count [s].
        clock: ``"wall"`` (stamps from the monotonic clock) or ``"lockstep"`` (cycles × period).
        timebase: the master's time (a simulated one: each SYNC one period after the last, at the earliest).
    """

    def __init__(self, config: DeployConfig, link: BusLink, handlers: dict[int, Handler],
                 beat: Callable[[float], None], *, deadline_s: float, clock: Clock, timebase: TimeBase) -> None:
        n = len(config.drives)
        self.n = n
        self.mode: OperatingMode = config.mode
        self.link = link
        self.handlers = handlers
        self.beat = beat
        self.deadline_s = deadline_s
        self.lockstep = clock == "lockstep"
        self.time = timebase
        self._simulated = timebase if isinstance(timebase, SimulatedTime) else None
        self._next_sync = 0.0  # simulated time base: the earliest instant of the next SYNC
        self.period_s = config.period_s
        self.period_ns = round(config.period_s * 1e9)
        self.units = conv.UnitTable.of([d.scaling for d in config.drives])
        self.has_velocity = config.velocity_mapped
        self.tpdos: dict[int, _Tpdo] = {}
        self.rpdos: list[Rpdo] = []
        self.all_bits = 0
        self._build(config)
        self.position = np.zeros(n)  # the latest TPDO positions [counts]
        self.target = np.zeros(n)  # the cycle's targets in drive units (as floats), then as integers:
        self.target_int = np.zeros(n, dtype=np.int64)
        self.no_targets = [0] * n
        self._sync = can.Message(arbitration_id=ob.SYNC_COB, data=b"", is_extended_id=False)
        self.sync_task: can.broadcastmanager.CyclicSendTaskABC | None = None  # the kernel's SYNC, when it sends it
        self._deadline = 0.0  # a TPDO received later missed the latest SYNC's deadline
        self._last_tpdo_at = 0.0
        self.sync_at = 0.0  # when the SYNC of the latest cycle came, on the time base [s] (0: none yet)
        self._last_q = np.zeros(n)
        self._last_dq = np.zeros(n)
        self._last_stamp_ns = 0
        self.have_sample = False

    def _build(self, config: DeployConfig) -> None:
        n = self.n
        fmt = "<"
        fields: dict[str, list[int]] = {name: [-1] * n for name in ("statusword", "position", "velocity", "torque")}
        bit = 1
        offset = 0
        for i, d in enumerate(config.drives):
            for p in d.tpdos:
                for e in p.entries:
                    if e.name in fields:
                        fields[e.name][i] = len(fmt) - 1
                    fmt += e.fmt
                self.tpdos[p.cob_id] = _Tpdo(offset, offset + p.size, bit, i)
                offset += p.size
                self.all_bits |= bit
                bit <<= 1
            for p in d.rpdos:
                sources = tuple(i if e.name == "controlword" else n + i if e.name.startswith("target") else 2 * n
                                for e in p.entries)
                msg = can.Message(arbitration_id=p.cob_id, data=bytearray(p.size), is_extended_id=False)
                pick = operator.itemgetter(*sources) if len(sources) > 1 else _single(sources[0])
                self.rpdos.append(Rpdo(msg, p.codec, pick))
        self._image = bytearray(offset)
        self._image_codec = struct.Struct(fmt)
        count = len(fmt) - 1
        self._decoded = np.zeros(count + 1)  # the decoded image as floats, and a 0 for unmapped objects
        self._pick = {name: np.array([k if k >= 0 else count for k in idx]) for name, idx in fields.items()}
        self._statusword_at = fields["statusword"]
        self._words = [0] * (2 * n + 1)  # controlwords, targets, 0: what the RPDOs pick from

    # ---- receive ---------------------------------------------------------------------------------------------
    def on_frame(self, msg: can.Message, now: float) -> int:
        """Handle one received frame; returns the TPDO's bit when it is a fresh TPDO, else 0."""
        if msg.is_error_frame:
            self.link.on_error_frame(msg, now)
            return 0
        tpdo = self.tpdos.get(msg.arbitration_id)
        if tpdo is not None:
            if len(msg.data) != tpdo.end - tpdo.start:
                self.link.stats.malformed += 1
                return 0
            if now > self._deadline:  # past the deadline
                self.link.stats.late_tpdos += 1
                return 0
            if now > self._last_tpdo_at:
                self._last_tpdo_at = now
            self._image[tpdo.start:tpdo.end] = msg.data
            return tpdo.bit
        handler = self.handlers.get(msg.arbitration_id)
        if handler is None or msg.is_remote_frame:
            self.link.stats.unknown += 1
        else:
            handler(msg, now)
        return 0

    def exchange(self) -> int:
        """One cycle's SYNC, then receive until every TPDO is in or the deadline passes; returns the bits received.

        The SYNC is the master's own (sent here) or, with ``bus.sync: kernel``, the kernel's broadcast manager's
        (``start_kernel_sync``): then this waits for it, so the cycle begins when the SYNC went out. A TPDO is on
        time when this thread received it within the deadline after the SYNC (by the time base). Frames still
        queued from before the SYNC (the previous cycle's late TPDOs) count for no cycle; a second SYNC while
        the TPDOs come in (this thread fell behind the kernel's) starts the cycle again from it.
        """
        link = self.link
        bus = link.bus
        assert bus is not None
        on_frame = self.on_frame
        monotonic = self.time.now
        t0, got = self._await_kernel_sync() if self.sync_task is not None else (self._send_sync(), 0)
        if t0 is None:
            return 0
        deadline = self._deadline
        all_bits = self.all_bits
        while got != all_bits:
            now = monotonic()
            try:
                msg = bus.recv(deadline - now if now < deadline else 0.0)
            except can.CanError as exc:  # SocketCAN: ENETDOWN (link down), ENODEV (adapter gone)
                link.receive_failed(exc)
                break
            if msg is None:
                break
            if self.sync_task is not None and msg.arbitration_id == ob.SYNC_COB and not msg.is_error_frame:
                link.stats.late_syncs += 1
                t0 = self._sync_received(monotonic())
                deadline, got = self._deadline, 0
                continue
            got |= on_frame(msg, monotonic())
        if got:
            link.frames_received()
        wait = self._last_tpdo_at - t0
        if wait > link.stats.max_wait_s:
            link.stats.max_wait_s = wait
        return got

    def _drain(self) -> bool:
        """Every frame still queued to its handler, none counting for a cycle; False when the receive failed."""
        bus = self.link.bus
        assert bus is not None
        self._deadline = -1.0  # every TPDO still queued is the previous cycle's
        try:
            while (msg := bus.recv(0.0)) is not None:
                self.on_frame(msg, self.time.now())
        except can.CanError as exc:
            self.link.receive_failed(exc)
            return False
        return True

    def _send_sync(self) -> float | None:
        """The master's SYNC (on a simulated time base one period after the last, at the earliest); its time."""
        if self._simulated is not None and self.time.now() < self._next_sync:
            self._simulated.advance(self._next_sync - self.time.now())
        if not self._drain():
            return None
        t0 = self.sync_at = self.time.now()
        self.beat(t0)
        self._sync_received(t0)
        self._next_sync = t0 + self.period_s
        self.link.send(self._sync)
        return t0

    def _await_kernel_sync(self) -> tuple[float | None, int]:
        """The kernel's SYNC that begins this cycle and the TPDO bits already in after it: the newest SYNC already
        queued (a cycle behind the kernel's skips to it, counting the SYNCs it skipped in ``late_syncs``), else
        the next one, waited for at most two periods (none: ``missed_syncs``, and None)."""
        bus = self.link.bus
        assert bus is not None
        monotonic = self.time.now
        self._deadline = -1.0  # until a SYNC: every TPDO queued is an earlier cycle's
        t0: float | None = None
        got = 0
        try:
            while (msg := bus.recv(0.0)) is not None:
                if msg.arbitration_id == ob.SYNC_COB and not msg.is_error_frame:
                    if t0 is not None:
                        self.link.stats.late_syncs += 1
                    t0, got = self._sync_received(monotonic()), 0
                    # queued: it came a whole period after the last (the task keeps its period), not now
                    self.sync_at = self.sync_at + self.period_s if self.sync_at else t0
                else:
                    got |= self.on_frame(msg, monotonic())
            limit = monotonic() + 2.0 * self.period_s
            while t0 is None and (msg := bus.recv(max(0.0, limit - monotonic()))) is not None:
                if msg.arbitration_id == ob.SYNC_COB and not msg.is_error_frame:
                    t0 = self.sync_at = self._sync_received(monotonic())  # waited for: it came now
                else:
                    self.on_frame(msg, monotonic())
        except can.CanError as exc:
            self.link.receive_failed(exc)
            return None, 0
        if t0 is None:
            self.link.stats.missed_syncs += 1
            return None, 0
        self.beat(t0)
        return t0, got

    def _sync_received(self, t0: float) -> float:
        """A cycle begins with the SYNC at ``t0``: its TPDOs count until the deadline after it."""
        self._last_tpdo_at = t0
        self._deadline = t0 + self.deadline_s
        return t0

    def start_kernel_sync(self) -> None:
        """``bus.sync: kernel``: SYNC every period from the kernel's broadcast manager (python-can
        ``send_periodic``; on SocketCAN a BCM task, which keeps its period while this process stalls)."""
        bus = self.link.bus
        assert bus is not None
        if self.sync_task is None:
            self.sync_task = bus.send_periodic(self._sync, self.period_s, store_task=False)

    def stop_kernel_sync(self) -> None:
        """Shutdown: the kernel's SYNC task stopped (when it runs)."""
        task, self.sync_task = self.sync_task, None
        if task is not None:
            task.stop()

    def stale_flags(self, got: int) -> list[int]:
        """Per-joint status bits (Python ints: cheaper than numpy scalars), STALE where a TPDO is missing."""
        flags = [0] * self.n
        missing = self.all_bits & ~got
        if missing:
            stats = self.link.stats
            stats.missed_cycles += 1
            for tpdo in self.tpdos.values():
                if missing & tpdo.bit:
                    stats.missed_tpdos += 1
                    flags[tpdo.joint] |= _STALE
        return flags

    def decode(self) -> list[int]:
        """Unpack the process image; returns the statuswords (the rest waits for ``joint_state``)."""
        values = self._image_codec.unpack_from(self._image)
        self._decoded[:-1] = values
        return [values[k] for k in self._statusword_at]

    def joint_state(self, flags: list[int], cycles: int) -> JointState:
        """The decoded image in SI with ``flags`` as the status; stamped by the clock (lockstep: cycles × period)."""
        u = self.units
        n = self.n
        decoded = self._decoded
        pick = self._pick
        self.position = position = decoded[pick["position"]]
        q = conv.counts_to_rad(position, u.rad_per_count, u.zero_offset, out=np.empty(n))
        stamp = cycles * self.period_ns if self.lockstep else round(self.time.now() * 1e9)
        dt = (stamp - self._last_stamp_ns) / 1e9 if self.have_sample else 0.0
        if self.has_velocity:
            velocity = decoded[pick["velocity"]]
            dq = conv.cps_to_rad_s(velocity, u.rad_per_count, out=velocity)
        elif dt > 0:
            dq = q - self._last_q
            dq *= 1.0 / dt
        else:
            dq = np.zeros(n)
        if dt > 0:
            ddq = dq - self._last_dq
            ddq *= 1.0 / dt
        else:
            ddq = np.zeros(n)
        torque = decoded[pick["torque"]]
        tau = conv.permille_to_nm(torque, u.nm_per_permille, out=torque)
        self._last_q, self._last_dq, self._last_stamp_ns, self.have_sample = q, dq, stamp, True
        return JointState(q, dq, ddq, tau, stamp, np.array(flags, dtype=np.uint32))

    # ---- send ------------------------------------------------------------------------------------------------
    def targets_from(self, values: np.ndarray) -> list[int]:
        """The command in drive units, one integer per drive."""
        u = self.units
        out = self.target
        if self.mode is OperatingMode.CST:
            conv.nm_to_permille(values, u.nm_per_permille, out=out)
        elif self.mode is OperatingMode.CSV:
            conv.rad_s_to_cps(values, u.rad_per_count, out=out)
        else:
            conv.rad_to_counts(values, u.rad_per_count, u.zero_offset, out=out)
        self.target_int[:] = out
        return self.target_int.tolist()

    def hold_targets(self) -> list[int]:
        """Targets that do nothing: zero torque or velocity, the measured position (CSP)."""
        if self.mode is OperatingMode.CSP:
            self.target_int[:] = self.position
            return self.target_int.tolist()
        return self.no_targets

    def send_rpdos(self, controlwords: list[int], targets: list[int]) -> bool:
        """Each drive's RPDOs: controlword and target packed with the PDO's precompiled format; False when a
        send failed."""
        ok = True
        words = self._words
        n = self.n
        words[:n] = controlwords
        words[n:2 * n] = targets
        send = self.link.send
        for r in self.rpdos:
            r.codec.pack_into(r.message.data, 0, *r.pick(words))
            ok = send(r.message) and ok
        return ok
