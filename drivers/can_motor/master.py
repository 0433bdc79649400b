"""``CanMotorInterface``: N CiA-402 drives on one python-can bus behind the hal joint interface.

Bring-up (``configure()``), each step with its own timeout and an error naming the node and the step:

1. NMT reset communication, then wait for every drive's boot-up message;
2. SDO configuration: device type check (0x1000), PDO communication and mapping (0x1400/0x1600/0x1800/
   0x1A00), heartbeat producer 0x1017 and consumer 0x1016 (the drive watches the master), cycle period
   0x1006, rated torque 0x6076 and current 0x6075, mode 0x6060, max torque 0x6072, quick stop option
   0x605A and deceleration 0x6085, abort connection option 0x6007, following error window 0x6065;
3. NMT start, then wait for every drive's OPERATIONAL heartbeat;
4. (``activate()``) the CiA-402 enable sequence, shutdown → switch on, one transition per cycle through
   the cyclic exchange, checking the statusword after each; enable operation goes out with the first
   command (so the brake is released with a real torque, not a zero target) and a drive that does not
   reach OPERATION ENABLED within ``enable_step`` is flagged DRIVE_FAULT with an "enable_failed" event;
5. the cyclic exchange: ``read()`` sends SYNC and collects every drive's TPDOs until all are in or the
   deadline passes; ``write()`` sends the RPDOs (controlword and target).

SDO and NMT go through the ``canopen`` library (its ``RemoteNode`` SDO client and NMT master) with a
``can.Notifier`` thread during bring-up only. The cyclic path is single-threaded: the control thread
receives directly from the bus, so there is no thread hand-off per cycle; it unpacks with precompiled
``struct`` formats into preallocated arrays. Frames that arrive between cycles (heartbeats, EMCY, error
frames) are handled at the next ``read()``.

Monitoring, reported per joint in ``JointState.status`` for the safety supervisor:

- ``STALE``: a TPDO missing at the deadline, judged by the bus's receive stamp of the frame (so a stall of
  the control thread after the frames came in is not a miss); one stamped after the deadline is discarded
  (counted in ``late_tpdos``). A TPDO delayed past the next SYNC cannot be told from a fresh one (CANopen
  TPDOs carry no sequence number);
- ``COMM_LOST``: no drive heartbeat for ``heartbeat_timeout_ms``, the drive not OPERATIONAL, or the
  controller bus-off (an error frame, repeated failed sends, or a receive that raised: the interface down or
  gone; ``read()`` then stops receiving for that cycle and returns; a bus-off inferred from failed sends alone
  ends with the first fresh TPDO, ``BusMonitor.on_frames_received``); and, latched until the next
  ``configure()``, a drive that rebooted (a boot-up message after bring-up: its SDO configuration is lost,
  even if it starts itself again). A rebooted drive is never enabled again (disable voltage), and
  ``persisting()`` names it for the operator;
- ``DRIVE_FAULT``: statusword FAULT / FAULT REACTION ACTIVE, or an EMCY not yet reset (code 0x0000 with
  the error register clear: a reset that leaves error register bits set repaired one error of several);
- ``NOT_ENABLED``, ``BRAKE_ENGAGED`` (power stage off: the drive's brake holds), ``LIMIT`` (statusword bit 11).

The master's own heartbeat (the drives consume it, 0x1016, and react by 0x6007 when it stops) is sent by
a small keeper thread while the interface is not active, and by ``read()`` itself while active, so that a
hung control loop stops the heartbeat and the drives stop themselves.

``JointCommand(brake=True)`` (stop categories 0 and 1) sends the configured ``brake_command`` (quick stop,
disable operation or disable voltage) to every drive; the drives' brakes engage when their power stage
is off. A drive in QUICK STOP ACTIVE (by its 0x6007 reaction, say) gets disable voltage (transition 12)
unless the brake command is quick stop: disable operation has no transition out of that state, and the
drive would stay powered (with quick stop it is on its ramp, which ends in SWITCH ON DISABLED by itself).
A later command without ``brake`` re-enables them one transition per cycle. A drive in FAULT is
re-enabled only after ``reset_faults()`` (one rising edge of controlword bit 7 per call, sent also while
braking, so that an operator reset of a latched FAULT can clear the drives before the run state machine's
reset; a drive that refuses it stays in FAULT until the next call).
"""

from __future__ import annotations

import operator
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal, cast

import can
import canopen
import numpy as np
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from drivers.can_motor import cia402, emcy
from drivers.can_motor import objects as ob
from drivers.can_motor.bus_state import BusMonitor, BusState
from drivers.can_motor.capture import CanCapture
from drivers.can_motor.cia402 import State
from drivers.can_motor.config import DeployConfig, DriveConfig
from drivers.can_motor.objects import NmtCommand, NmtState, OperatingMode
from drivers.can_motor.pdo import PdoLayout
from drivers.can_motor.units import UnitTable, nm_to_permille, rad_s_to_cps, rad_to_counts
from hal.errors import CommTimeoutError, CommunicationError, ConfigError
from hal.interface import JointInterface
from hal.types import CommandMode, JointCommand, JointState, JointStatus, WriteStatus

Clock = Literal["wall", "lockstep"]

_BRAKE_COMMAND = {
    "quick_stop": cia402.Command.QUICK_STOP,
    "disable_operation": cia402.Command.DISABLE_OPERATION,
    "disable_voltage": cia402.Command.DISABLE_VOLTAGE,
}
#: transition 12: with 16 (enable operation) the only way out of QUICK STOP ACTIVE that a master commands
_QUICK_STOP_OFF = cia402.TRANSITIONS[(State.QUICK_STOP_ACTIVE, State.SWITCH_ON_DISABLED)]
_DISABLE_VOLTAGE = cia402.Command.DISABLE_VOLTAGE.word
_POWERED = (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE)
_STALE, _COMM_LOST, _DRIVE_FAULT = int(JointStatus.STALE), int(JointStatus.COMM_LOST), int(JointStatus.DRIVE_FAULT)
_NOT_ENABLED, _BRAKE_ENGAGED = int(JointStatus.NOT_ENABLED), int(JointStatus.BRAKE_ENGAGED)
_LIMIT = int(JointStatus.LIMIT)
_ENABLE_OPERATION = cia402.Command.ENABLE_OPERATION.word
_OPERATIONAL = int(NmtState.OPERATIONAL)
_SW_LIMIT = cia402.SW_INTERNAL_LIMIT
#: how canopen's ``SdoCommunicationError`` begins for a timeout (``SdoClient.read_response``); its other texts
#: are protocol errors
_SDO_NO_RESPONSE = "No SDO response"
#: the status flags of a drive that is not OPERATION ENABLED, by its state (None: no valid statusword yet)
_STATE_FLAGS: dict[State | None, int] = {
    s: _NOT_ENABLED | (_DRIVE_FAULT if s in (State.FAULT, State.FAULT_REACTION_ACTIVE) else 0)
    | (0 if s in _POWERED else _BRAKE_ENGAGED)
    for s in (*State, None)
}


def _single(k: int) -> Callable[[list[int]], tuple[int, ...]]:
    """An RPDO that maps one object: its value from the cycle's list, as a 1-tuple (as ``itemgetter`` of
    several items gives)."""
    return lambda words: (words[k],)


@dataclass(frozen=True, slots=True)
class DriveEvent:
    """Something a drive or the bus did (EMCY, heartbeat lost or back, reboot, bus state)."""

    t: float  # time.monotonic() [s]
    node: int  # 0: the bus
    kind: str  # "emcy", "emcy_reset", "heartbeat_lost", "heartbeat_back", "rebooted", "bus", "estop",
    # "enable_failed", "deactivate_failed"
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


@dataclass(slots=True)
class _Tpdo:
    start: int  # its bytes in the process image: [start, end)
    end: int
    bit: int
    joint: int


@dataclass(slots=True)
class _Rpdo:
    message: can.Message
    codec: struct.Struct
    pick: Callable[[list[int]], tuple[int, ...]]  # its values from [controlwords..., targets..., 0]


@dataclass
class _NodeWatch:
    last_heartbeat: float = 0.0
    nmt: int = -1
    lost: bool = False
    started: bool = False  # bring-up's NMT start is done: a boot-up message from now on is a reboot
    rebooted: bool = False  # latched until the next configure()
    emcy_active: int = 0  # the last EMCY error code, 0 once a reset says every error is repaired
    booted: threading.Event = field(default_factory=threading.Event)


class CanMotorInterface(JointInterface):
    """CiA-402 drives on one bus; one drive per joint, in the config's (= the robot's) joint order.

    Args:
        config: the deploy configuration (``exort.assembly.deploy_config.load_deploy``).
        joint_names: the robot's joint names; must equal the config's (default: the config's).
        clock: ``"wall"`` (stamps from the monotonic clock) or ``"lockstep"`` (stamps = cycles × period,
            for an emulator on the ``sync`` clock).
        bus: an open python-can bus to use (default: opened from ``config.bus``; closed at shutdown).
        deadline_s: override of the TPDO deadline after SYNC [s].
        on_estop: called with True/False when the configured CAN e-stop frame says pressed/released.
        can_log: capture every frame on the bus to this .asc/.blf/.log file (``CanCapture``: a separate
            listener, no file I/O in the cycle), from ``configure()`` to ``shutdown()``.
    """

    supported_modes: ClassVar[frozenset[CommandMode]] = frozenset(CommandMode)

    def __init__(self, config: DeployConfig, joint_names: list[str] | None = None, *, clock: Clock = "wall",
                 bus: can.BusABC | None = None, deadline_s: float | None = None,
                 on_estop: Callable[[bool], None] | None = None, can_log: str | Path | None = None) -> None:
        names = config.joint_names if joint_names is None else list(joint_names)
        if names != config.joint_names:
            raise ConfigError(f"the deploy config's joints {config.joint_names} differ from the robot's {names}",
                              file=config.source or None, key="drives")
        if clock not in ("wall", "lockstep"):
            raise ValueError(f"clock must be 'wall' or 'lockstep', not {clock!r}")
        super().__init__(names)
        self.config = config
        self.clock: Clock = clock
        self.mode: OperatingMode = config.mode
        self.command_mode = self.mode.command_mode
        self.period_s = config.period_s
        self.deadline_s = config.timeouts.tpdo_deadline * self.period_s if deadline_s is None else deadline_s
        self.on_estop = on_estop
        self.can_log = can_log
        self.capture: CanCapture | None = None
        self._own_bus = bus is None
        self.bus: can.BusABC | None = bus
        self.units = UnitTable.of([d.scaling for d in config.drives])
        self.stats = BusCycleStats()
        self.bus_monitor = BusMonitor()
        self.events: deque[DriveEvent] = deque(maxlen=512)
        self.estop_pressed = False
        self._watch = [_NodeWatch() for _ in config.drives]
        self._index = {d.node_id: i for i, d in enumerate(config.drives)}
        n = self.n
        self._has_velocity = config.velocity_mapped
        self._tpdos: dict[int, _Tpdo] = {}
        self._rpdos: list[_Rpdo] = []
        self._all_bits = 0
        self._build_cyclic()
        # the latest TPDO values in drive units, decoded from the process image at each read()
        self._statusword = [0] * n
        self._position = np.zeros(n)
        self._controlword = [0] * n
        self._prev_controlword = [0] * n
        self._target = np.zeros(n)  # the cycle's targets in drive units (as floats), then as integers:
        self._target_int = np.zeros(n, dtype=np.int64)
        self._no_targets = [0] * n
        self._all_enabled = False  # every drive OPERATION ENABLED at the last read()
        self._states: list[State | None] = [None] * n
        self._fault_reset = [False] * n
        self._sync = can.Message(arbitration_id=ob.SYNC_COB, data=b"", is_extended_id=False)
        self._heartbeat = can.Message(arbitration_id=ob.heartbeat_cob(config.master.node_id),
                                      data=bytearray((int(NmtState.OPERATIONAL),)), is_extended_id=False)
        self._heartbeat_period = config.master.heartbeat_ms / 1000.0
        self._next_heartbeat = 0.0
        self._keeper: threading.Thread | None = None
        self._keeper_stop = threading.Event()
        self._network: canopen.Network | None = None
        self._sync_wall = 0.0  # time.time() of the latest SYNC: the bus stamps frames on this clock
        self._deadline_wall = 0.0  # a TPDO stamped later missed the latest SYNC's deadline
        self._last_tpdo_wall = 0.0
        self._last_q = np.zeros(n)
        self._last_dq = np.zeros(n)
        self._last_stamp_ns = 0
        self._have_sample = False
        self.state = JointState.zeros(n)
        self._hb_timeout = [d.heartbeat_timeout_ms / 1000.0 for d in config.drives]
        self._enabling = [0] * n  # cycles a drive has been commanded towards OPERATION ENABLED in vain
        brake = _BRAKE_COMMAND[config.brake_command]
        self._brake_word = brake.word
        # to a drive in QUICK STOP ACTIVE (``_off_word``): quick stop leaves it on its ramp, any other command is 12
        self._brake_word_in_quick_stop = (brake.word if brake is cia402.Command.QUICK_STOP
                                          else cast(cia402.Command, _QUICK_STOP_OFF.command).word)
        self._enable_cycles = max(2, round(config.timeouts.enable_step / self.period_s))
        self._period_ns = round(self.period_s * 1e9)

    # ---- set-up of the cyclic tables ----------------------------------------------------------------------
    def _build_cyclic(self) -> None:
        """The process image and the precompiled formats of the cyclic path.

        Every TPDO's payload is copied on receipt into its slice of one bytearray, the process image, which
        ``read()`` decodes with a single precompiled ``struct`` (the TPDO formats back to back); each object
        is then picked out of the decoded values by a precomputed index per drive (an object a drive does not
        map reads 0). Each RPDO packs with its own precompiled ``struct`` from one list per cycle,
        [controlwords..., targets..., 0], picked by a precomputed ``itemgetter``.
        """
        n = self.n
        fmt = "<"
        fields: dict[str, list[int]] = {name: [-1] * n for name in
                                        ("statusword", "position", "velocity", "torque")}
        bit = 1
        offset = 0
        for i, d in enumerate(self.config.drives):
            for p in d.tpdos:
                for e in p.entries:
                    if e.name in fields:
                        fields[e.name][i] = len(fmt) - 1
                    fmt += e.fmt
                self._tpdos[p.cob_id] = _Tpdo(offset, offset + p.size, bit, i)
                offset += p.size
                self._all_bits |= bit
                bit <<= 1
            for p in d.rpdos:
                sources = tuple(i if e.name == "controlword" else n + i if e.name.startswith("target") else 2 * n
                                for e in p.entries)
                msg = can.Message(arbitration_id=p.cob_id, data=bytearray(p.size), is_extended_id=False)
                pick = operator.itemgetter(*sources) if len(sources) > 1 else _single(sources[0])
                self._rpdos.append(_Rpdo(msg, p.codec, pick))
        self._image = bytearray(offset)
        self._image_codec = struct.Struct(fmt)
        count = len(fmt) - 1
        self._decoded = np.zeros(count + 1)  # the decoded image as floats, and a 0 for unmapped objects
        self._pick = {name: np.array([k if k >= 0 else count for k in idx]) for name, idx in fields.items()}
        self._statusword_at = fields["statusword"]
        self._words = [0] * (2 * n + 1)  # controlwords, targets, 0: what the RPDOs pick from
        self._enable_all = [_ENABLE_OPERATION] * n
        self._service: dict[int, Callable[[can.Message, float], None]] = {}
        for i, d in enumerate(self.config.drives):
            self._service[ob.heartbeat_cob(d.node_id)] = self._heartbeat_handler(i)
            self._service[ob.emcy_cob(d.node_id)] = self._emcy_handler(i)
            self._service[ob.sdo_tx_cob(d.node_id)] = self._ignore
        self._service[ob.NMT_COB] = self._ignore
        self._service[ob.SYNC_COB] = self._ignore
        self._service[ob.heartbeat_cob(self.config.master.node_id)] = self._ignore
        if self.config.estop is not None:
            self._service[self.config.estop.cob_id] = self._estop_handler

    # ---- frame handlers (cyclic path and bring-up) --------------------------------------------------------
    def _ignore(self, msg: can.Message, now: float) -> None:
        return None

    def _heartbeat_handler(self, i: int) -> Callable[[can.Message, float], None]:
        watch = self._watch[i]
        node = self.config.drives[i].node_id

        def on_heartbeat(msg: can.Message, now: float) -> None:
            if len(msg.data) != 1:
                self.stats.malformed += 1
                return
            state = msg.data[0] & 0x7F
            if state == NmtState.BOOT_UP:
                if watch.started:
                    watch.rebooted = True
                    self.events.append(DriveEvent(now, node, "rebooted", f"node {node} sent a boot-up message"))
                watch.booted.set()
            if watch.lost:
                watch.lost = False
                self.events.append(DriveEvent(now, node, "heartbeat_back", f"node {node}: heartbeat back"))
            watch.nmt = state
            watch.last_heartbeat = now

        return on_heartbeat

    def _emcy_handler(self, i: int) -> Callable[[can.Message, float], None]:
        watch = self._watch[i]
        node = self.config.drives[i].node_id

        def on_emcy(msg: can.Message, now: float) -> None:
            event = emcy.decode_emcy(node, msg.data, msg.timestamp)
            if event is None:
                self.stats.malformed += 1
                return
            if event.all_clear:
                watch.emcy_active = 0
                self.events.append(DriveEvent(now, node, "emcy_reset", str(event)))
            elif event.is_reset:  # one error repaired, the error register shows others: still a fault
                watch.emcy_active = watch.emcy_active or emcy.GENERIC_ERROR
                self.events.append(DriveEvent(now, node, "emcy_reset", f"{event}; errors remain"))
            else:
                watch.emcy_active = event.code
                self.events.append(DriveEvent(now, node, "emcy", str(event)))

        return on_emcy

    def _estop_handler(self, msg: can.Message, now: float) -> None:
        assert self.config.estop is not None
        pressed = bytes(msg.data) == self.config.estop.payload
        if pressed != self.estop_pressed:
            self.estop_pressed = pressed
            self.events.append(DriveEvent(now, 0, "estop", "CAN e-stop " + ("pressed" if pressed else "released")))
            if self.on_estop is not None:
                self.on_estop(pressed)

    def _on_frame(self, msg: can.Message, now: float) -> int:
        """Handle one received frame; returns the TPDO's bit when it is a fresh TPDO, else 0."""
        if msg.is_error_frame:
            self.stats.error_frames += 1
            before = self.bus_monitor.state
            after = self.bus_monitor.on_error_frame(msg.arbitration_id, msg.data)
            if after is not before:
                self.events.append(DriveEvent(now, 0, "bus", f"CAN controller {before.name} -> {after.name}"))
            return 0
        tpdo = self._tpdos.get(msg.arbitration_id)
        if tpdo is not None:
            if len(msg.data) != tpdo.end - tpdo.start:
                self.stats.malformed += 1
                return 0
            stamp = msg.timestamp
            if stamp < self._sync_wall or stamp > self._deadline_wall:  # the previous cycle's, or past the deadline
                self.stats.late_tpdos += 1
                return 0
            if stamp > self._last_tpdo_wall:
                self._last_tpdo_wall = stamp
            self._image[tpdo.start:tpdo.end] = msg.data
            return tpdo.bit
        handler = self._service.get(msg.arbitration_id)
        if handler is None or msg.is_remote_frame:
            self.stats.unknown += 1
        else:
            handler(msg, now)
        return 0

    def _send(self, msg: can.Message) -> bool:
        assert self.bus is not None
        try:
            self.bus.send(msg)
        except can.CanError:
            self.stats.send_failures += 1
            before = self.bus_monitor.state
            self.bus_monitor.on_send(False)
            if self.bus_monitor.state is not before:
                self.events.append(DriveEvent(time.monotonic(), 0, "bus", "CAN sends failing: BUS_OFF"))
            return False
        self.bus_monitor.on_send(True)
        return True

    # ---- bring-up ---------------------------------------------------------------------------------------
    def _fail(self, drive: DriveConfig, step: str, what: str, timeout: bool = False) -> CommunicationError:
        where = f"{self.config.source}: " if self.config.source else ""
        message = f"{where}{drive.label}: bring-up step {step}: {what}"
        return CommTimeoutError(message) if timeout else CommunicationError(message)

    def _configure(self) -> None:
        cfg = self.config
        if self.bus is None:
            try:
                self.bus = can.Bus(interface=cfg.bus.interface, channel=cfg.bus.channel, bitrate=cfg.bus.bitrate)
            except (can.CanError, OSError, ValueError) as exc:
                raise CommunicationError(
                    f"{cfg.source or 'deploy config'}: cannot open CAN bus {cfg.bus.interface}/{cfg.bus.channel}: {exc}"
                ) from None
        if self.can_log is not None:
            self.capture = CanCapture(cfg.bus, self.can_log)
        network = canopen.Network(self.bus)
        nodes = []
        for d in cfg.drives:
            node = canopen.RemoteNode(d.node_id, str(d.eds))
            node.sdo.RESPONSE_TIMEOUT = cfg.timeouts.sdo
            node.sdo.MAX_RETRIES = 1
            network.add_node(node)
            nodes.append(node)
        self._network = network
        notifier = can.Notifier(self.bus, [_Forward(self, network)], timeout=0.01)
        try:
            self._reset_and_boot()
            self._start_keeper()
            for d, node in zip(cfg.drives, nodes, strict=True):
                self._configure_drive(d, node)
            self._start_nodes()
        except BaseException:
            self._stop_keeper()
            raise
        finally:
            notifier.stop(timeout=1.0)
        self._read_states_after_start()

    def _reset_and_boot(self) -> None:
        cfg = self.config
        for w in self._watch:
            w.booted.clear()
            w.started = False
        for d in cfg.drives:
            self._send(can.Message(arbitration_id=ob.NMT_COB, data=bytes((NmtCommand.RESET_COMMUNICATION, d.node_id)),
                                   is_extended_id=False))
        deadline = time.monotonic() + cfg.timeouts.boot
        for d, w in zip(cfg.drives, self._watch, strict=True):
            if not w.booted.wait(max(0.0, deadline - time.monotonic())):
                raise self._fail(d, "1 (NMT reset communication)",
                                 f"no boot-up message within {cfg.timeouts.boot:g} s (is the drive powered, "
                                 f"its node id {d.node_id} and the bitrate {cfg.bus.bitrate} right?)", timeout=True)

    def _sdo_failure(self, d: DriveConfig, step: str, what: str, exc: SdoCommunicationError) -> CommunicationError:
        """An SDO exchange that failed without an abort: ``CommTimeoutError`` when no response came in time (canopen:
        "No SDO response received"), else a protocol error (``CommunicationError``: an unexpected command
        specifier, a toggle bit mismatch, another object's index echoed back, as when a second client shares the
        SDO channel), with canopen's text. ``what``: the object, "reading 0x1000:00 (device type)"."""
        if str(exc).startswith(_SDO_NO_RESPONSE):
            return self._fail(d, step, f"{what}: no SDO response within {self.config.timeouts.sdo:g} s", timeout=True)
        return self._fail(d, step, f"{what}: SDO protocol error: {exc}")

    def _configure_drive(self, d: DriveConfig, node: canopen.RemoteNode) -> None:
        step = "2 (SDO configuration)"

        def write(index: int, sub: int, fmt: str, value: int, what: str) -> None:
            try:
                node.sdo.download(index, sub, struct.pack("<" + fmt, value))
            except SdoAbortedError as exc:
                raise self._fail(d, step, f"writing 0x{index:04X}:{sub:02X} ({what}) = 0x{value & 0xFFFFFFFF:X} "
                                          f"was refused: SDO abort {exc}") from None
            except SdoCommunicationError as exc:
                raise self._sdo_failure(d, step, f"writing 0x{index:04X}:{sub:02X} ({what})", exc) from None

        try:
            device_type = struct.unpack("<I", node.sdo.upload(ob.DEVICE_TYPE, 0)[:4].ljust(4, b"\0"))[0]
        except SdoAbortedError as exc:
            raise self._fail(d, step, f"reading 0x1000:00 (device type) was refused: SDO abort {exc}") from None
        except SdoCommunicationError as exc:
            raise self._sdo_failure(d, step, "reading 0x1000:00 (device type)", exc) from None
        if device_type & 0xFFFF != ob.PROFILE_402:
            raise self._fail(d, step, f"0x1000 device type 0x{device_type:08X} is not a CiA 402 drive")
        for comm, mapping, layouts in ((ob.RPDO_COMM, ob.RPDO_MAP, d.rpdos), (ob.TPDO_COMM, ob.TPDO_MAP, d.tpdos)):
            kind = "RPDO" if comm == ob.RPDO_COMM else "TPDO"
            for k in range(4):
                default_cob = (ob.rpdo_cob if comm == ob.RPDO_COMM else ob.tpdo_cob)(d.node_id, k)
                p: PdoLayout | None = layouts[k] if k < len(layouts) else None
                cob = p.cob_id if p is not None else default_cob
                write(comm + k, 1, "I", cob | ob.PDO_INVALID, f"{kind}{k + 1} COB-ID, invalid")
                if p is None:
                    continue
                write(mapping + k, 0, "B", 0, f"{kind}{k + 1} mapping count")
                for sub, entry in enumerate(p.entries, start=1):
                    write(mapping + k, sub, "I", entry.mapping, f"{kind}{k + 1} mapping entry {sub}: {entry.name}")
                write(mapping + k, 0, "B", len(p.entries), f"{kind}{k + 1} mapping count")
                write(comm + k, 2, "B", p.transmission_type, f"{kind}{k + 1} transmission type")
                write(comm + k, 1, "I", cob, f"{kind}{k + 1} COB-ID")
        s = d.scaling
        master = self.config.master
        write(ob.PRODUCER_HEARTBEAT, 0, "H", d.heartbeat_ms, "producer heartbeat time [ms]")
        write(ob.CONSUMER_HEARTBEAT, 1, "I", master.node_id << 16 | master.drive_consumer_ms,
              f"consumer heartbeat: master node {master.node_id}, {master.drive_consumer_ms} ms")
        write(ob.COMM_CYCLE_PERIOD, 0, "I", round(self.period_s * 1e6), "communication cycle period [µs]")
        write(ob.RATED_TORQUE, 0, "I", s.rated_torque_mnm, "motor rated torque [mN·m]")
        write(ob.RATED_CURRENT, 0, "I", s.rated_current_ma, "motor rated current [mA]")
        write(ob.MODES_OF_OPERATION, 0, "b", int(d.mode), f"modes of operation ({d.mode.name})")
        write(ob.MAX_TORQUE, 0, "H", d.max_torque_permille, "max torque [‰]")
        write(ob.QUICK_STOP_OPTION, 0, "h", d.quick_stop_option, "quick stop option code")
        write(ob.QUICK_STOP_DECELERATION, 0, "I", round(d.quick_stop_deceleration / abs(s.rad_per_count)),
              "quick stop deceleration [counts/s²]")
        write(ob.ABORT_CONNECTION_OPTION, 0, "h", d.abort_connection_option, "abort connection option code")
        write(ob.FOLLOWING_ERROR_WINDOW, 0, "I", round(d.following_error_window / abs(s.rad_per_count)),
              "following error window [counts]")

    def _start_nodes(self) -> None:
        cfg = self.config
        for w in self._watch:
            w.nmt = -1
        for d in cfg.drives:
            self._send(can.Message(arbitration_id=ob.NMT_COB, data=bytes((NmtCommand.START, d.node_id)),
                                   is_extended_id=False))
        deadline = time.monotonic() + cfg.timeouts.nmt_start
        for d, w in zip(cfg.drives, self._watch, strict=True):
            while w.nmt != NmtState.OPERATIONAL:
                if time.monotonic() > deadline:
                    raise self._fail(d, "3 (NMT start)", f"no OPERATIONAL heartbeat within "
                                     f"{cfg.timeouts.nmt_start:g} s (last NMT state {w.nmt:#x})", timeout=True)
                time.sleep(0.001)
        now = time.monotonic()
        for w in self._watch:
            w.last_heartbeat = now
            w.started = True
            w.rebooted = False
            w.lost = False

    def _read_states_after_start(self) -> None:
        self._exchange()
        self._have_sample = False
        self._read()

    # ---- master heartbeat -------------------------------------------------------------------------------------
    def _start_keeper(self) -> None:
        if self._keeper is not None or self._heartbeat_period <= 0:
            return
        self._keeper_stop.clear()

        def keep() -> None:
            while not self._keeper_stop.wait(self._heartbeat_period):
                self._send(self._heartbeat)

        self._send(self._heartbeat)
        self._keeper = threading.Thread(target=keep, name="exort-can-heartbeat", daemon=True)
        self._keeper.start()

    def _stop_keeper(self) -> None:
        if self._keeper is not None:
            self._keeper_stop.set()
            self._keeper.join(timeout=1.0)
            self._keeper = None

    # ---- cyclic exchange --------------------------------------------------------------------------------
    def _exchange(self) -> int:
        """SYNC, then receive until every TPDO is in or the deadline passes; returns the bits received.

        A TPDO is on time when the bus stamped it within the deadline after the SYNC, not when this thread
        got to read it: after a stall of the control thread the frames already queued are still read
        (without waiting) and judged by their receive stamps.
        """
        assert self.bus is not None
        bus = self.bus
        t0 = time.monotonic()
        if self._keeper is None and self._heartbeat_period > 0 and t0 >= self._next_heartbeat:
            self._send(self._heartbeat)
            self._next_heartbeat = t0 + self._heartbeat_period
        sync_wall = time.time()
        self._sync_wall = self._last_tpdo_wall = sync_wall
        self._deadline_wall = sync_wall + self.deadline_s
        self._send(self._sync)
        deadline = t0 + self.deadline_s
        got = 0
        all_bits = self._all_bits
        on_frame = self._on_frame
        monotonic = time.monotonic
        while got != all_bits:
            now = monotonic()
            try:
                msg = bus.recv(deadline - now if now < deadline else 0.0)
            except can.CanError as exc:  # SocketCAN: ENETDOWN (link down), ENODEV (adapter gone)
                self._receive_failed(exc)
                break
            if msg is None:
                break
            got |= on_frame(msg, monotonic())
        if got and self.bus_monitor.on_frames_received():  # a bus-off inferred from failed sends is over
            self.events.append(DriveEvent(monotonic(), 0, "bus",
                                          f"TPDOs received again: BUS_OFF -> {self.bus_monitor.state.name}"))
        wait = self._last_tpdo_wall - sync_wall
        if wait > self.stats.max_wait_s:
            self.stats.max_wait_s = wait
        return got

    def _receive_failed(self, exc: can.CanError) -> None:
        """A receive raised: the interface is down or gone. The bus monitor takes the controller to be bus-off
        (COMM_LOST on every joint from this cycle's state on), with one "bus" event per loss."""
        self.stats.receive_failures += 1
        before = self.bus_monitor.state
        self.bus_monitor.on_receive_failed()
        if before is not BusState.BUS_OFF:
            self.events.append(DriveEvent(time.monotonic(), 0, "bus",
                                          f"CAN receive failed ({exc}): {before.name} -> BUS_OFF"))

    def _read(self) -> JointState:
        got = self._exchange()
        now = time.monotonic()
        stats = self.stats
        stats.cycles += 1
        n = self.n
        flags = [0] * n  # per-joint JointStatus bits, as Python ints (cheaper than numpy scalars)
        missing = self._all_bits & ~got
        if missing:
            stats.missed_cycles += 1
            for tpdo in self._tpdos.values():
                if missing & tpdo.bit:
                    stats.missed_tpdos += 1
                    flags[tpdo.joint] |= _STALE
        values = self._image_codec.unpack_from(self._image)
        decoded = self._decoded
        decoded[:-1] = values
        statuswords = [values[k] for k in self._statusword_at]
        self._statusword = statuswords
        bus_off = self.bus_monitor.state is BusState.BUS_OFF
        states = self._states
        enabling, enable_cycles, hb_timeout = self._enabling, self._enable_cycles, self._hb_timeout
        decode = cia402.decode_statusword
        enabled = 0
        for i, w in enumerate(self._watch):
            f = flags[i]
            if w.last_heartbeat and not w.lost and now - w.last_heartbeat > hb_timeout[i]:
                w.lost = True
                node = self.config.drives[i].node_id
                self.events.append(DriveEvent(now, node, "heartbeat_lost",
                                              f"node {node}: no heartbeat for {self._hb_timeout[i] * 1000:.0f} ms"))
            if w.lost or bus_off or w.rebooted or w.nmt != _OPERATIONAL:
                f |= _COMM_LOST
            if w.emcy_active:
                f |= _DRIVE_FAULT
            sw = statuswords[i]
            state = decode(sw)
            states[i] = state
            if state is State.OPERATION_ENABLED and not w.rebooted:  # (write() takes a rebooted one out)
                enabled += 1
            else:
                f |= _STATE_FLAGS[state]
                if state is not State.FAULT:
                    self._fault_reset[i] = False
            if sw & _SW_LIMIT:
                f |= _LIMIT
            if enabling[i] > enable_cycles:
                f |= _DRIVE_FAULT
                if enabling[i] == enable_cycles + 1:
                    enabling[i] += 1
                    self.events.append(DriveEvent(now, self.config.drives[i].node_id, "enable_failed",
                                                  self._enable_failure(i, self.config.drives[i], state,
                                                                       self.config.timeouts.enable_step)))
            flags[i] = f
        self._all_enabled = enabled == n
        u = self.units
        pick = self._pick
        self._position = position = decoded[pick["position"]]
        q = position * u.rad_per_count
        q += u.zero_offset
        stamp = stats.cycles * self._period_ns if self.clock == "lockstep" else time.monotonic_ns()
        dt = (stamp - self._last_stamp_ns) / 1e9 if self._have_sample else 0.0
        if self._has_velocity:
            dq = decoded[pick["velocity"]]
            dq *= u.rad_per_count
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
        tau = decoded[pick["torque"]]
        tau *= u.nm_per_permille
        self._last_q, self._last_dq, self._last_stamp_ns, self._have_sample = q, dq, stamp, True
        self.state = JointState(q, dq, ddq, tau, stamp, np.array(flags, dtype=np.uint32))
        return self.state

    def _write(self, command: JointCommand) -> WriteStatus:
        n = self.n
        cw = self._controlword
        states = self._states
        if command.brake:  # a drive in FAULT with a reset asked gets the edge (15: its power stage stays off)
            for i in range(n):
                if states[i] is State.FAULT and self._fault_reset[i]:
                    cw[i] = self._enable_word(i)
                else:
                    cw[i] = self._off_word(states[i])
            self._enabling = [0] * n
            targets = self._hold_targets()
        else:
            if command.mode is not self.command_mode:
                raise ValueError(f"this interface drives its joints in {self.mode.name} "
                                 f"({self.command_mode.value} commands), not {command.mode.value}")
            if self._all_enabled:  # the cyclic steady state
                cw[:] = self._enable_all
                if any(self._enabling):
                    self._enabling = [0] * n
            else:
                watch = self._watch
                for i in range(n):
                    if watch[i].rebooted:  # its power-on defaults: never enabled again (latched until configure())
                        cw[i] = _DISABLE_VOLTAGE
                        self._enabling[i] = 0
                    elif states[i] is State.OPERATION_ENABLED:
                        cw[i] = _ENABLE_OPERATION
                        self._enabling[i] = 0
                    else:
                        cw[i] = self._enable_word(i)
                        if states[i] is not State.FAULT and self._enabling[i] <= self._enable_cycles:
                            self._enabling[i] += 1
            targets = self._targets_from(command.values)
        ok = self._send_rpdos(targets)
        return WriteStatus.OK if ok else WriteStatus.DRIVER_ERROR

    def _off_word(self, state: State | None) -> int:
        """The controlword that powers a drive in ``state`` off: ``brake_command``, except in QUICK STOP ACTIVE,
        which only transitions 12 (disable voltage) and 16 (enable operation) leave: there disable operation
        (or any command but quick stop, whose ramp ends in SWITCH ON DISABLED by itself: 0x605A options 0-2)
        gets disable voltage, transition 12. One comparison: real-time safe."""
        return self._brake_word_in_quick_stop if state is State.QUICK_STOP_ACTIVE else self._brake_word

    def _enable_word(self, i: int) -> int:
        """The controlword that moves drive i one transition towards OPERATION ENABLED; for a drive in FAULT
        with a reset asked, the rising edge of bit 7 (which uses the request up), else disable voltage. A drive
        whose statusword no state has (``decode_statusword`` None) gets disable voltage: no command is safe to
        send towards a state that is not known, and disable voltage (bits 0-3 0000, bit 1 clear) triggers no
        transition but those that take the power stage off. Real-time safe: table look-ups."""
        state = self._states[i]
        if state is None:
            return _DISABLE_VOLTAGE
        if state is State.OPERATION_ENABLED:
            return _ENABLE_OPERATION
        if state is State.FAULT:
            if not self._fault_reset[i] or self._prev_controlword[i] & cia402.CW_FAULT_RESET:
                return _DISABLE_VOLTAGE  # (bit 7 low first, for the edge)
            self._fault_reset[i] = False  # one edge per request: a drive that refuses it waits for the next
            return cia402.Command.FAULT_RESET.word
        t = cia402.next_transition(state, State.OPERATION_ENABLED)
        return _DISABLE_VOLTAGE if t is None or t.command is None else t.command.word

    def _targets_from(self, values: np.ndarray) -> list[int]:
        """The command in drive units, one integer per drive."""
        u = self.units
        out = self._target
        if self.mode is OperatingMode.CST:
            nm_to_permille(values, u.nm_per_permille, out=out)
        elif self.mode is OperatingMode.CSV:
            rad_s_to_cps(values, u.rad_per_count, out=out)
        else:
            rad_to_counts(values, u.rad_per_count, u.zero_offset, out=out)
        self._target_int[:] = out
        return self._target_int.tolist()

    def _hold_targets(self) -> list[int]:
        """Targets that do nothing: zero torque or velocity, the measured position (CSP)."""
        if self.mode is OperatingMode.CSP:
            self._target_int[:] = self._position
            return self._target_int.tolist()
        return self._no_targets

    def _send_rpdos(self, targets: list[int]) -> bool:
        """Each drive's RPDOs: controlword and target packed with the PDO's precompiled format."""
        ok = True
        cw = self._controlword
        words = self._words
        n = self.n
        words[:n] = cw
        words[n:2 * n] = targets
        send = self._send
        for r in self._rpdos:
            r.codec.pack_into(r.message.data, 0, *r.pick(words))
            ok = send(r.message) and ok
        self._prev_controlword[:] = cw
        return ok

    # ---- lifecycle ----------------------------------------------------------------------------------------
    def _activate(self) -> None:
        """The enable sequence up to SWITCHED ON: one transition per cycle, each checked in the statusword
        within its timeout (``timeouts.enable_step`` from the drive's arrival in a state it has not shown
        before in this activation). The last one, enable operation (4), goes out with the first command, so that a
        drive releases its brake together with the first real torque, never with a zero target: the route
        never enters OPERATION ENABLED (``cia402.ROUTE_HELD``), so a drive found there is taken back by
        disable operation (5), and one in QUICK STOP ACTIVE by disable voltage (12), not enable operation (16).

        A drive already in FAULT when its first statusword comes in (a fault latched before bring-up) gets
        one fault reset (the operator's activation is the decision to clear it; the drive refuses while the
        cause persists, and the step times out naming its last EMCY). A drive that goes to FAULT during the
        sequence, or again after that reset, is never reset here: activation fails at once, naming it."""
        timeout = self.config.timeouts.enable_step
        since = [time.monotonic()] * self.n
        # the states each drive has shown: the step's timer restarts only in a new one, so a drive that goes
        # back and forth (e.g. falls back to SWITCH ON DISABLED at every switch on) cannot hold it off for ever
        # (at most one restart per state: activation ends within len(State) + 1 steps)
        seen: list[set[State | None]] = [{s} for s in self._states]
        latched: list[bool | None] = [None] * self.n  # per drive: a fault from before, still being reset
        reset_asked = [False] * self.n  # its one fault reset has been asked for
        next_cycle = time.monotonic()
        while True:
            self._read()
            now = time.monotonic()
            pending = False
            for i, d in enumerate(self.config.drives):
                state = self._states[i]
                if state not in seen[i]:
                    since[i] = now
                    seen[i].add(state)
                faulted = state is State.FAULT or state is State.FAULT_REACTION_ACTIVE
                if latched[i] is None and state is not None:
                    latched[i] = faulted
                elif latched[i] and not faulted:
                    latched[i] = False  # reset done: a fault from now on is a new one
                if state is State.SWITCHED_ON:
                    continue
                pending = True
                if faulted and not latched[i]:
                    raise CommunicationError(self._enable_failure(i, d, state, None))
                if state is State.FAULT and not reset_asked[i]:
                    self._fault_reset[i] = reset_asked[i] = True
                if now - since[i] > timeout:
                    raise CommTimeoutError(self._enable_failure(i, d, state, timeout, held=True))
            if not pending:
                break
            for i in range(self.n):
                self._controlword[i] = self._switch_on_word(i)
            self._send_rpdos(self._hold_targets())
            next_cycle += self.period_s
            time.sleep(max(0.0, next_cycle - time.monotonic()))
        self._stop_keeper()
        self._next_heartbeat = 0.0
        self._enabling = [0] * self.n

    def _switch_on_word(self, i: int) -> int:
        """Bring-up: the controlword that moves drive i one transition towards SWITCHED ON without entering
        OPERATION ENABLED (``cia402.ROUTE_HELD``; a drive in FAULT as in ``_enable_word``)."""
        state = self._states[i]
        if state is State.SWITCHED_ON:
            return cia402.Command.SWITCH_ON.word
        if state is State.FAULT:
            return self._enable_word(i)
        t = None if state is None else cia402.next_transition(state, State.SWITCHED_ON, held=True)
        return _DISABLE_VOLTAGE if t is None or t.command is None else t.command.word

    def _enable_failure(self, i: int, d: DriveConfig, state: State | None, timeout: float | None,
                        held: bool = False) -> str:
        """Why drive i failed the enable sequence: stuck in ``state`` for ``timeout`` [s], or (``timeout``
        None) gone to FAULT during it; ``held``: in bring-up, on its way to SWITCHED ON."""
        where = f"{self.config.source}: " if self.config.source else ""
        if state is None:
            return f"{where}{d.label}: bring-up step 4 (enable): no TPDO with a valid statusword for {timeout:g} s"
        sw = f"statusword 0x{int(self._statusword[i]):04X}"
        if timeout is None:
            text = (f"{where}{d.label}: bring-up step 4 (enable): the drive went to {state.label} during the enable "
                    f"sequence ({sw}); bring-up does not reset a fault it saw arise")
        else:
            t = (cia402.next_transition(state, State.SWITCHED_ON, held=True) if held
                 else cia402.next_transition(state, State.OPERATION_ENABLED))
            step = (f"transition {t.number} ({t.command.name.lower().replace('_', ' ')})" if t and t.command
                    else "enable")
            text = f"{where}{d.label}: bring-up step 4 (enable), {step}: {sw} still {state.label} after {timeout:g} s"
        if self._watch[i].emcy_active:
            text += f"; last EMCY 0x{self._watch[i].emcy_active:04X}"
            for e in reversed(self.events):
                if e.node == d.node_id and e.kind == "emcy":
                    text += f" ({e.text})"
                    break
        return text

    def _deactivate(self) -> None:
        """Torque off with brakes: the brake command to every drive (``_off_word``: disable voltage in QUICK
        STOP ACTIVE) until none has its power stage on, for at most ``max(timeouts.enable_step, 2 s)``; a drive
        still powered then is a ``CommTimeoutError`` (and a "deactivate_failed" event) naming it and its state
        (the last one it sent when its TPDOs have stopped) and, when the controller is bus-off (the interface
        lost, say), saying so. Not real-time (it sleeps)."""
        self._start_keeper()
        wait = max(self.config.timeouts.enable_step, 2.0)
        deadline = time.monotonic() + wait
        while True:
            self._controlword[:] = [self._off_word(s) for s in self._states]
            self._send_rpdos(self._hold_targets())
            self._read()
            if all(s not in _POWERED for s in self._states):
                return
            if time.monotonic() > deadline:
                break
            time.sleep(self.period_s)
        where = f"{self.config.source}: " if self.config.source else ""
        stale = self.state.status & _STALE
        powered = ", ".join(f"{d.label} {'no statusword, last ' if stale[i] else ''}{s.label}"
                            for i, (d, s) in enumerate(zip(self.config.drives, self._states, strict=True))
                            if s in _POWERED)
        text = f"{where}deactivate: power stage still on after {wait:g} s of {self.config.brake_command}: {powered}"
        if self.bus_monitor.state is BusState.BUS_OFF:
            text += (f"; the CAN controller is BUS_OFF: each drive reacts by its 0x6007 abort connection option "
                     f"{self.config.master.drive_consumer_ms} ms after the master's last heartbeat")
        self.events.append(DriveEvent(time.monotonic(), 0, "deactivate_failed", text))
        raise CommTimeoutError(text)

    def _shutdown(self) -> None:
        self._stop_keeper()
        if self.capture is not None:
            self.capture.stop()
        if self.bus is not None:
            if self._network is not None:  # bring-up began: leave the drives PRE-OPERATIONAL (no PDOs)
                for d in self.config.drives:
                    self._send(can.Message(arbitration_id=ob.NMT_COB,
                                           data=bytes((NmtCommand.ENTER_PRE_OPERATIONAL, d.node_id)),
                                           is_extended_id=False))
            if self._own_bus:
                self.bus.shutdown()
            self.bus = None

    # ---- operator actions (not real-time) --------------------------------------------------------------------
    def reset_faults(self) -> int:
        """Ask every drive in FAULT for one fault reset (one rising edge of controlword bit 7) at the next
        writes, with or without ``brake`` (the reset leads to SWITCH ON DISABLED: the power stage stays off).
        A drive that refuses it (its cause persists) stays in FAULT until the next call, also once the cause
        has gone. A rebooted drive stays COMM_LOST (``persisting``). Returns how many drives were asked. Any
        thread (sets flags the cyclic path reads)."""
        asked = 0
        for i, s in enumerate(self._states):
            if s is State.FAULT:
                self._fault_reset[i] = True
                asked += 1
        return asked

    def persisting(self) -> list[str]:
        """What no reset clears, each named for the operator: a drive that rebooted since bring-up (it runs its
        power-on defaults, COMM_LOST and never enabled until the next ``configure()``). Any thread."""
        return [f"{d.label} rebooted: it runs its power-on defaults; re-run configure (restart the session)"
                for d, w in zip(self.config.drives, self._watch, strict=True) if w.rebooted]

    @property
    def faulted(self) -> bool:
        """True while a drive is in FAULT or reports DRIVE_FAULT (e.g. an EMCY not yet reset), as last read."""
        return any(s is State.FAULT for s in self._states) or bool((self.state.status & _DRIVE_FAULT).any())

    def drive_states(self) -> dict[str, str]:
        """Joint → CiA-402 state name, as last read."""
        return {name: (s.label if s is not None else "unknown") for name, s in zip(self.joint_names, self._states,
                                                                                  strict=True)}

    def summary(self) -> dict[str, object]:
        """Counters and recent events for a session summary."""
        s = self.stats
        return {
            "cycles": s.cycles, "missed_tpdos": s.missed_tpdos, "missed_cycles": s.missed_cycles,
            "late_tpdos": s.late_tpdos, "malformed_frames": s.malformed, "unknown_frames": s.unknown,
            "error_frames": s.error_frames, "send_failures": s.send_failures, "receive_failures": s.receive_failures,
            "max_tpdo_wait_ms": round(s.max_wait_s * 1e3, 3), "bus_state": self.bus_monitor.state.name,
            "worst_bus_state": self.bus_monitor.worst.name, "drive_states": self.drive_states(),
            "events": [f"{e.kind}: {e.text}" for e in self.events],
        }


class _Forward(can.Listener):
    """Bring-up only: frames to the driver's handlers and to canopen (SDO responses, heartbeats)."""

    def __init__(self, driver: CanMotorInterface, network: canopen.Network) -> None:
        self.driver = driver
        self.network = network

    def on_message_received(self, msg: can.Message) -> None:
        now = time.monotonic()
        if msg.is_error_frame:
            self.driver._on_frame(msg, now)
            return
        handler = self.driver._service.get(msg.arbitration_id)
        if handler is not None:
            handler(msg, now)
        if not msg.is_remote_frame:
            self.network.notify(msg.arbitration_id, msg.data, msg.timestamp)

    def stop(self) -> None:
        return None
