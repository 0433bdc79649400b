"""The CAN master's bring-up: NMT reset and boot-up, SDO configuration, NMT start; and leaving the bus.

Steps (each with its own timeout and an error naming the node and the step; the enable sequence, step 4,
is ``power.PowerControl.enable``):

1. NMT reset communication, then wait for every drive's boot-up message;
2. SDO configuration: device type (0x1000), identity (0x1018, as far as the config gives it), PDO
   communication and mapping, then the parameters of ``sdo_plan.parameter_settings`` by the drive
   profile's rule per object (written; read and compared where read-only; skipped where absent): heartbeat
   producer and consumer, cycle period, rated torque 0x6076 (read and checked) and rated current 0x6075
   (read and kept; both written only when the config says ``write_motor_data``), mode (read back from
   0x6061), torque limit, quick stop, abort connection option, following error window (not in CST);
3. NMT start, then wait for every drive's OPERATIONAL heartbeat.

SDO and NMT go through the ``canopen`` library with a ``can.Notifier`` thread during bring-up only; on a
simulated time base (lockstep with emulated drives that answer inside the master's send) there is no
thread: the frames received are handed on after every send and while a step waits, and waits pass on
that time base, so a step's timeout is met or missed the same way on any machine.
Units: SDO values in drive units (counts, mN·m, mA, ‰, µs, ms), converted here from the SI config.
Not real-time: it blocks on the drives and raises ``CommunicationError`` / ``CommTimeoutError``.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import can
import canopen
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from drivers.can_motor import objects as ob
from drivers.can_motor.capture import CanCapture
from drivers.can_motor.config import VIRTUAL_ONE_PROCESS, DeployConfig, DriveConfig
from drivers.can_motor.heartbeat import NodeWatcher
from drivers.can_motor.link import BusLink
from drivers.can_motor.objects import NmtCommand, NmtState, OperatingMode
from drivers.can_motor.pdo import PdoLayout
from drivers.can_motor.profile import Rule
from drivers.can_motor.sdo_plan import IDENTITY_NAMES, Setting, parameter_settings
from drivers.can_motor.timebase import SimulatedTime
from drivers.can_motor.units import JointScaling
from hal.errors import CommTimeoutError, CommunicationError

#: how often a waiting step looks again [s]
POLL_S = 0.001
#: how canopen's ``SdoCommunicationError`` begins for a timeout (``SdoClient.read_response``); its other texts
#: are protocol errors
_SDO_NO_RESPONSE = "No SDO response"


class BringUp:
    """Steps 1-3 for the drives of ``config`` on ``link``'s bus (opened here when the link has none).

    Args:
        config: the deploy configuration.
        link: the bus and its counters.
        nodes: the node watch (boot-up and heartbeat states; its keeper sends the master's heartbeat).
        on_frame: the cyclic path's frame handler, for error frames during bring-up.
        can_log: capture every frame to this file from ``configure()`` on (``CanCapture``).
    """

    def __init__(self, config: DeployConfig, link: BusLink, nodes: NodeWatcher,
                 on_frame: Callable[[can.Message, float], int], can_log: str | Path | None) -> None:
        self.config = config
        self.link = link
        self.simulated = isinstance(link.time, SimulatedTime)  # frames handed on by hand_on(), no notifier
        self.nodes = nodes
        self.on_frame = on_frame
        self.can_log = can_log
        self.capture: CanCapture | None = None
        self.network: canopen.Network | None = None
        self._forward: _Forward | None = None
        self.configured: list[tuple[DriveConfig, canopen.RemoteNode]] = []  # consumer time written: disarm them
        self.rated_torque_mnm: dict[int, int] = {}  # node → 0x6076 as read, for drives with rated_torque: drive
        self.rated_current_ma: dict[int, int] = {}  # node → 0x6075 as read, for drives whose profile has it

    def configure(self) -> None:
        """Open the bus if needed, then steps 1-3, with the master's heartbeat from step 2 on."""
        cfg = self.config
        if self.link.bus is None:
            try:
                self.link.bus = can.Bus(interface=cfg.bus.interface, channel=cfg.bus.channel, bitrate=cfg.bus.bitrate)
            except (can.CanError, OSError, ValueError) as exc:
                raise CommunicationError(
                    f"{cfg.source or 'deploy config'}: cannot open CAN bus {cfg.bus.interface}/{cfg.bus.channel}: {exc}"
                ) from None
        if self.can_log is not None:
            self.capture = CanCapture(cfg.bus, self.can_log, transmitted=master_cob_ids(cfg))
        network = _HandingNetwork(self.link.bus, self) if self.simulated else canopen.Network(self.link.bus)
        self._forward = _Forward(self, network)
        nodes = []
        for d in cfg.drives:
            node = canopen.RemoteNode(d.node_id, str(d.eds))
            node.sdo.RESPONSE_TIMEOUT = cfg.timeouts_of(d).sdo
            node.sdo.MAX_RETRIES = 1
            network.add_node(node)
            nodes.append(node)
        self.network = network
        self.configured = []
        with self._frames_handed_on():
            try:
                self._reset_and_boot()
                self.nodes.start_keeper()
                for d, node in zip(cfg.drives, nodes, strict=True):
                    _SdoConfiguration(self, d, node).run()
                    self.configured.append((d, node))
                self._start_nodes()
            except BaseException:
                self.nodes.stop_keeper()
                raise

    @contextmanager
    def _frames_handed_on(self) -> Iterator[None]:
        """While inside: received frames go to the handlers and canopen (a notifier thread, or on a simulated
        time base after every send and wait)."""
        bus = self.link.bus
        assert bus is not None and self._forward is not None
        notifier = None if self.simulated else can.Notifier(bus, [self._forward], timeout=0.01)
        try:
            yield
        finally:
            if notifier is not None:
                notifier.stop(timeout=1.0)
            self.hand_on()

    def hand_on(self) -> None:
        """Simulated time base: every frame received so far to the handlers and canopen (else the notifier
        thread does it)."""
        bus = self.link.bus
        if bus is None or self._forward is None or not self.simulated:
            return
        while (msg := bus.recv(0.0)) is not None:
            self._forward.on_message_received(msg)

    def wait_until(self, done: Callable[[], bool], timeout: float) -> bool:
        """Whether ``done()`` holds within ``timeout`` [s] on the master's time base, looking every ``POLL_S``."""
        clock = self.link.time
        deadline = clock.now() + timeout
        while True:
            self.hand_on()
            if done():
                return True
            if clock.now() >= deadline:
                return False
            clock.sleep(min(POLL_S, deadline - clock.now()))

    def fail(self, drive: DriveConfig, step: str, what: str, timeout: bool = False) -> CommunicationError:
        message = f"{self.link.where}{drive.label}: bring-up step {step}: {what}"
        return CommTimeoutError(message) if timeout else CommunicationError(message)

    def _nmt(self, command: NmtCommand, node_id: int) -> None:
        self.link.send(can.Message(arbitration_id=ob.NMT_COB, data=bytes((command, node_id)), is_extended_id=False))

    def _reset_and_boot(self) -> None:
        cfg = self.config
        for w in self.nodes.watch:
            w.booted.clear()
            w.started = False
        for d in cfg.drives:
            self._nmt(NmtCommand.RESET_COMMUNICATION, d.node_id)
        start = self.link.time.now()
        for d, w in sorted(zip(cfg.drives, self.nodes.watch, strict=True), key=lambda dw: cfg.timeouts_of(dw[0]).boot):
            boot = cfg.timeouts_of(d).boot
            if not self.wait_until(w.booted.is_set, max(0.0, start + boot - self.link.time.now())):
                if cfg.bus.interface == "virtual" and not any(v.booted.is_set() for v in self.nodes.watch):
                    raise self.fail(d, "1 (NMT reset communication)", f"no drive answered on the virtual bus "
                                    f"{cfg.bus.channel!r} within {boot:g} s: {VIRTUAL_ONE_PROCESS}", timeout=True)
                raise self.fail(d, "1 (NMT reset communication)",
                                f"no boot-up message within {boot:g} s (is the drive powered, "
                                f"its node id {d.node_id} and the bitrate {cfg.bus.bitrate} right?)", timeout=True)

    def _start_nodes(self) -> None:
        cfg = self.config
        watch = self.nodes.watch
        for w in watch:
            w.nmt = -1
        for d in cfg.drives:
            self._nmt(NmtCommand.START, d.node_id)
        started = self.link.time.now()
        for d, w in zip(cfg.drives, watch, strict=True):  # each drive within its own timeout from the start
            wait = cfg.timeouts_of(d).nmt_start
            if not self.wait_until(lambda w=w: w.nmt == NmtState.OPERATIONAL,  # type: ignore[misc]
                                   max(0.0, started + wait - self.link.time.now())):
                raise self.fail(d, "3 (NMT start)", f"no OPERATIONAL heartbeat within {wait:g} s (last NMT "
                                f"state {w.nmt:#x})", timeout=True)
        now = self.link.time.now()
        for w in watch:
            w.last_heartbeat = now
            w.started = True
            w.rebooted = False
            w.lost = False

    def scalings(self) -> list[JointScaling]:
        """The drives' scalings with the rated torque that bring-up read where the config says ``drive``."""
        return [replace(d.scaling, rated_torque=self.rated_torque_mnm[d.node_id] / 1000.0)
                if d.node_id in self.rated_torque_mnm else d.scaling for d in self.config.drives]

    def disarm_consumers(self) -> None:
        """Shutdown, while the master's heartbeat still goes: consumer time 0 (0x1016:01) in every drive whose
        configuration wrote one, so that the heartbeat stopping next is no loss to them (no EMCY 0x8130, no
        0x6007 reaction). Every drive is tried; the first failure is raised after. Skipped while the controller
        is bus-off: nothing reaches the drives, which then react by 0x6007 as configured."""
        if self.link.bus is None or self.link.bus_off or not self.configured:
            return
        master = self.config.master.node_id
        failures: list[CommunicationError] = []
        with self._frames_handed_on():
            for d, node in self.configured:
                try:
                    _SdoConfiguration(self, d, node).write(ob.CONSUMER_HEARTBEAT, 1, "I", master << 16,
                                                           f"consumer heartbeat: master node {master}, off")
                except CommunicationError as exc:
                    failures.append(exc)
        self.configured = []
        if failures:
            raise failures[0]

    def leave_operational(self) -> None:
        """Shutdown: once bring-up began, leave the drives PRE-OPERATIONAL (no PDOs)."""
        if self.link.bus is not None and self.network is not None:
            for d in self.config.drives:
                self._nmt(NmtCommand.ENTER_PRE_OPERATIONAL, d.node_id)

    def stop_capture(self) -> None:
        """Shutdown, after the last frame the master sends: close the capture."""
        if self.capture is not None:
            self.capture.stop()


def master_cob_ids(config: DeployConfig) -> set[int]:
    """The COB-IDs the master sends: NMT, SYNC, its heartbeat, and each drive's SDO requests and RPDOs."""
    ids = {ob.NMT_COB, ob.SYNC_COB, ob.heartbeat_cob(config.master.node_id)}
    for d in config.drives:
        ids.add(ob.sdo_rx_cob(d.node_id))
        ids.update(p.cob_id for p in d.rpdos)
    return ids


class _SdoConfiguration:
    """Step 2 for one drive: every object written by SDO, each failure naming the object."""

    STEP = "2 (SDO configuration)"

    def __init__(self, bringup: BringUp, drive: DriveConfig, node: canopen.RemoteNode) -> None:
        self.bringup = bringup
        self.d = drive
        self.node = node

    def run(self) -> None:
        self._check_device_type()
        self._check_identity()
        self._pdos()
        self._parameters()

    def _failure(self, what: str, exc: SdoAbortedError | SdoCommunicationError) -> CommunicationError:
        """An SDO exchange that failed: refused by an abort, or without one ``CommTimeoutError`` when no response
        came in time (canopen: "No SDO response received"), else a protocol error (``CommunicationError``: an
        unexpected command specifier, a toggle bit mismatch, another object's index echoed back, as when a
        second client shares the SDO channel), with canopen's text. ``what``: the object, "reading 0x1000:00
        (device type)"."""
        fail = self.bringup.fail
        if isinstance(exc, SdoAbortedError):
            return fail(self.d, self.STEP, f"{what} was refused: SDO abort {exc}")
        if str(exc).startswith(_SDO_NO_RESPONSE):
            return fail(self.d, self.STEP, f"{what}: no SDO response within {self.node.sdo.RESPONSE_TIMEOUT:g} s",
                        timeout=True)
        return fail(self.d, self.STEP, f"{what}: SDO protocol error: {exc}")

    def write(self, index: int, sub: int, fmt: str, value: int, what: str) -> None:
        try:
            self.node.sdo.download(index, sub, struct.pack("<" + fmt, value))
        except SdoAbortedError as exc:
            raise self._failure(f"writing 0x{index:04X}:{sub:02X} ({what}) = 0x{value & 0xFFFFFFFF:X}", exc) from None
        except SdoCommunicationError as exc:
            raise self._failure(f"writing 0x{index:04X}:{sub:02X} ({what})", exc) from None

    def read(self, index: int, sub: int, fmt: str, what: str) -> int:
        """One object by SDO upload, as the integer of ``fmt`` (short answers padded with zeros)."""
        size = struct.calcsize("<" + fmt)
        try:
            data = self.node.sdo.upload(index, sub)
        except (SdoAbortedError, SdoCommunicationError) as exc:
            raise self._failure(f"reading 0x{index:04X}:{sub:02X} ({what})", exc) from None
        return int(struct.unpack("<" + fmt, data[:size].ljust(size, b"\0"))[0])

    def _check_device_type(self) -> None:
        device_type = self.read(ob.DEVICE_TYPE, 0, "I", "device type")
        if device_type & 0xFFFF != ob.PROFILE_402:
            raise self.bringup.fail(self.d, self.STEP, f"0x1000 device type 0x{device_type:08X} is not a CiA 402 drive")

    def _check_identity(self) -> None:
        """0x1018 must show every identity value the deploy config gives: a wrong or swapped drive is refused
        here, before its PDOs, its NMT start and any power-up."""
        for sub, expected in self.d.identity:
            name = IDENTITY_NAMES[sub]
            actual = self.read(ob.IDENTITY, sub, "I", name)
            if actual != expected:
                raise self.bringup.fail(self.d, self.STEP, (
                    f"0x1018:{sub:02X} ({name}) reads 0x{actual:08X}, the deploy config says 0x{expected:08X}: "
                    "a different drive than configured (or two drives swapped) is on this node id"))

    def _pdos(self) -> None:
        d, write = self.d, self.write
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

    def _parameters(self) -> None:
        """Every parameter of ``sdo_plan.parameter_settings`` by its profile's rule: written, read and compared
        (read-only on the drive), or skipped (absent on it, or not used in the mode)."""
        for x in parameter_settings(self.bringup.config, self.d):
            if x.rule is Rule.SKIP:  # absent on the drive: never read, nor its follow-up checks
                continue
            if x.rule is Rule.WRITE:
                self.write(x.index, x.sub, x.fmt, x.value, x.what)
            elif x.index == ob.RATED_TORQUE:
                self._check_rated_torque()
            elif x.index == ob.RATED_CURRENT:
                self._take_rated_current()
            elif x.rule is Rule.CHECK:
                self._check_read_only(x)
            if x.index == ob.MODES_OF_OPERATION:
                self._check_mode()

    def _check_read_only(self, x: Setting) -> None:
        """An object read-only on this drive (its profile) must already hold the value the config asks for."""
        actual = self.read(x.index, x.sub, x.fmt, x.what)
        if actual != x.value:
            raise self.bringup.fail(self.d, self.STEP, (
                f"{x.address} ({x.what}) is read-only on this drive (profile {self.d.profile.name}) and reads "
                f"{actual}; the deploy config asks for {x.value}: set it in the drive, or change the config"))

    def _check_rated_torque(self) -> None:
        """The drive's own motor data stays: its 0x6076 is the unit of every torque in ‰ (the targets, the torque
        limit). With ``rated_torque: drive`` it is taken (``rated_torque_mnm``), its 0x6072 max torque checked
        against the joint's peak; else it must be the config's ``rated_torque``."""
        d = self.d
        drive_mnm = self.read(ob.RATED_TORQUE, 0, "I", "motor rated torque [mN·m]")
        if d.rated_torque_from_drive:
            max_nm = d.max_torque_permille * drive_mnm / 1e6 * d.scaling.gear_ratio
            if drive_mnm == 0 or (d.peak_torque is not None and max_nm > d.peak_torque * (1.0 + 1e-9)):
                raise self.bringup.fail(d, self.STEP, (
                    f"0x6076 (motor rated torque) reads {drive_mnm} mN·m: max_torque_permille "
                    f"{d.max_torque_permille} ‰ of it × gear_ratio {d.scaling.gear_ratio:g} is {max_nm:g} N·m, "
                    f"{'no torque' if drive_mnm == 0 else f'beyond the joint peak {d.peak_torque:g} N·m'}"))
            self.bringup.rated_torque_mnm[d.node_id] = drive_mnm
            return
        if drive_mnm != d.scaling.rated_torque_mnm:
            raise self.bringup.fail(d, self.STEP, (
                f"0x6076 (motor rated torque) reads {drive_mnm} mN·m, but the deploy config's rated_torque is "
                f"{d.scaling.rated_torque:g} N·m ({d.scaling.rated_torque_mnm} mN·m): torques in ‰ would be wrong; "
                f"set rated_torque: {drive_mnm / 1000:g} (or drive), or write_motor_data: true to write it into "
                "the drive"))

    def _take_rated_current(self) -> None:
        """The drive's 0x6075, kept as read (``rated_current_ma``): the unit of its 0x6078 current in ‰ and of
        its current limits. 0 mA is refused: the drive's motor data was never set."""
        d = self.d
        ma = self.read(ob.RATED_CURRENT, 0, "I", "motor rated current [mA]")
        if ma == 0:
            raise self.bringup.fail(d, self.STEP, (
                "0x6075 (motor rated current) reads 0 mA: the drive's motor data is not set; set it with the "
                "vendor's tool, or write_motor_data: true to write it from rated_torque / torque_constant"))
        self.bringup.rated_current_ma[d.node_id] = ma

    def _check_mode(self) -> None:
        """0x6061 (modes of operation display) must show the mode written to 0x6060 within the SDO timeout: a
        drive that keeps its mode (one it does not support, or one it changes only in some states) is
        refused, naming the node and both modes."""
        d, bringup = self.d, self.bringup
        shown = [0]

        def changed() -> bool:
            shown[0] = self.read(ob.MODES_DISPLAY, 0, "b", "modes of operation display")
            return shown[0] == int(d.mode)

        if not bringup.wait_until(changed, bringup.config.timeouts_of(d).sdo):
            name = OperatingMode(shown[0]).name if shown[0] in tuple(OperatingMode) else "no mode exort knows"
            raise bringup.fail(d, self.STEP, f"0x6061 (modes of operation display) reads {shown[0]} ({name}) after "
                               f"0x6060 = {int(d.mode)} ({d.mode.name}): the drive did not change its mode")


class _Forward(can.Listener):
    """Bring-up only: frames to the master's handlers and to canopen (SDO responses, heartbeats)."""

    def __init__(self, bringup: BringUp, network: canopen.Network) -> None:
        self.bringup = bringup
        self.network = network

    def on_message_received(self, msg: can.Message) -> None:
        now = self.bringup.link.time.now()
        if msg.is_error_frame:
            self.bringup.on_frame(msg, now)
            return
        handler = self.bringup.nodes.handlers.get(msg.arbitration_id)
        if handler is not None:
            handler(msg, now)
        if not msg.is_remote_frame:
            self.network.notify(msg.arbitration_id, msg.data, msg.timestamp)

    def stop(self) -> None:
        return None


class _HandingNetwork(canopen.Network):
    """On a simulated time base: canopen's network that hands the frames received on after every send, so
    that an SDO response is in canopen's queue before its client waits for it."""

    def __init__(self, bus: can.BusABC, bringup: BringUp) -> None:
        super().__init__(bus)
        self._bringup = bringup

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        super().send_message(can_id, data, remote)
        self._bringup.hand_on()
