"""One emulated CiA-402 servo drive: NMT slave, power state machine, modes and faults.

Driven by ``emulator.bus.DriveEmulator`` (the bus, the thread, the shared ``Plant``) on its thread; the object
dictionary and PDOs are ``DriveDictionary``, the internal loops ``motion.DriveMotion``. Synchronous RPDOs take
effect at the next SYNC, controlword and targets together; TPDOs go out by their transmission type
(``tpdo.TpdoProducer``); SDO uploads of the actual values sample them live, SDO downloads of targets take
effect. Heartbeat producer (0x1017) and master consumer (0x1016, reaction 0x6007, also on leaving
OPERATIONAL); quick stop (0x605A 0-2, 5-6) and fault reaction (0x605E 0-2) ramp on 0x6085, the brake engaged
whenever the power stage is off. Modes CST, CSV (PI velocity loop), CSP (P loop over it), torque limit 0x6072;
faults with EMCY: over-current, following error (CSP, 0x6065), encoder, an open STO.
Units: drive units on the bus, SI towards the plant.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol, cast

import canopen

from drivers.can_motor import cia402, emcy
from drivers.can_motor import objects as ob
from drivers.can_motor.cia402 import State
from drivers.can_motor.emulator.dictionary import ODValue, Pdo
from drivers.can_motor.emulator.faults import FAULT_EMCY, Fault
from drivers.can_motor.emulator.motion import DriveMotion
from drivers.can_motor.emulator.sdo_server import DriveSdoServer
from drivers.can_motor.emulator.tpdo import TpdoProducer
from drivers.can_motor.emulator.tuning import DriveTuning
from drivers.can_motor.objects import NmtCommand, NmtState
from drivers.can_motor.profile import DriveProfile
from drivers.can_motor.units import JointScaling

#: the actual values an SDO upload samples live
_LIVE = frozenset({ob.POSITION_ACTUAL, ob.VELOCITY_ACTUAL, ob.TORQUE_ACTUAL, ob.CURRENT_ACTUAL})


class Transmit(Protocol):
    """Where a drive's SDO server sends its responses (the emulator)."""

    def send_message(self, can_id: int, data: bytes | bytearray) -> None: ...


class EmulatedDrive(DriveMotion):
    """One drive on joint ``joint_index`` of the emulator's plant.

    Args:
        node_id: CANopen node id (1-127).
        joint_index: the plant joint this drive moves.
        scaling: counts/‰ ↔ SI of this joint (the drive's own parameters).
        tuning: gains of the drive's internal loops.
        eds: the EDS file of the object dictionary.
        tx: the emulator's transmit function holder.
        profile: the drive family whose shape the dictionary takes (``DriveDictionary``).
    """

    def __init__(self, node_id: int, joint_index: int, scaling: JointScaling, tuning: DriveTuning,
                 eds: Path, tx: Transmit, profile: DriveProfile | None = None) -> None:
        self.id = node_id
        self.joint = joint_index
        self.scaling = scaling
        self.tuning = tuning
        super().__init__(node_id, eds, profile)
        self.network = tx  # canopen's SdoServer sends through ``self.network.send_message``
        self.sdo = DriveSdoServer(ob.sdo_rx_cob(node_id), ob.sdo_tx_cob(node_id), self)
        self.sdo.network = cast(canopen.Network, tx)
        self.tpdo_out = TpdoProducer(self._pack)
        self.injected: dict[Fault, float] = {}  # fault → parameter (count, delay [s]; 0 = persistent)
        self.events: list[str] = []  # a log of what the drive did, for tests and `exort emulate`
        self.pending_frames: list[tuple[int, bytes]] = []  # frames produced inside a state change
        self.q = 0.0  # the joint's state as last given by the emulator [rad], [rad/s]
        self.dq = 0.0
        self.power_on_reset()

    # ---- NMT ---------------------------------------------------------------------------------------------
    def power_on_reset(self) -> None:
        """Power on: load every default, boot up (sends the boot-up message when attached)."""
        self._load_defaults(0x0000, 0xFFFF)
        self.values[(ob.RATED_TORQUE, 0)] = self.scaling.rated_torque_mnm
        self.values[(ob.RATED_CURRENT, 0)] = self.scaling.rated_current_ma
        self._reset_application_state()
        self.nmt = NmtState.BOOT_UP
        self.build_pdos()

    def _reset_application_state(self) -> None:
        self.state = State.SWITCH_ON_DISABLED  # transitions 0 and 1 happen at power on
        self.controlword = 0
        self.fault_code = 0
        self.limit_active = False
        self.ramp_velocity = 0.0  # quick stop / fault reaction ramp reference [rad/s]
        self.integral = 0.0
        self.target_applied = {ob.TARGET_TORQUE: 0, ob.TARGET_VELOCITY: 0, ob.TARGET_POSITION: 0}
        self.target_pending: dict[int, int] = {}
        self.controlword_pending: int | None = None  # a synchronous RPDO's controlword, acted on at the next SYNC
        self.position_ff = 0.0
        self.tau = 0.0
        self.master_seen = 0.0  # time of the master's last heartbeat; 0 = monitoring not started
        self.master_lost = False  # the consumer timed out and the master has not been heard since
        self.sync_count = 0

    def on_nmt(self, command: int, now: float) -> list[tuple[int, bytes]]:
        """Handle an NMT command addressed to this node; returns frames to send."""
        out: list[tuple[int, bytes]] = []
        if command == NmtCommand.START:
            self.nmt = NmtState.OPERATIONAL
        elif command == NmtCommand.STOP:
            self._leave_operational()
            self.nmt = NmtState.STOPPED
        elif command == NmtCommand.ENTER_PRE_OPERATIONAL:
            self._leave_operational()
            self.nmt = NmtState.PRE_OPERATIONAL
        elif command in (NmtCommand.RESET_NODE, NmtCommand.RESET_COMMUNICATION):
            self._leave_operational()
            if command == NmtCommand.RESET_NODE:
                self._load_defaults(0x2000, 0xFFFF)
                self.values[(ob.RATED_TORQUE, 0)] = self.scaling.rated_torque_mnm
                self.values[(ob.RATED_CURRENT, 0)] = self.scaling.rated_current_ma
                self._reset_application_state()
            self._load_defaults(0x1000, 0x1FFF)
            self.build_pdos()
            self.master_seen = 0.0
            self.master_lost = False
            out.append(self.boot_up())
        self.events.append(f"NMT {NmtCommand(command).name} -> {self.nmt.name}")
        return out

    def boot_up(self) -> tuple[int, bytes]:
        """Enter PRE-OPERATIONAL; the boot-up frame."""
        self.nmt = NmtState.PRE_OPERATIONAL
        return ob.heartbeat_cob(self.id), b"\x00"

    def heartbeat(self) -> tuple[int, bytes]:
        return ob.heartbeat_cob(self.id), bytes((int(self.nmt),))

    def _leave_operational(self) -> None:
        """Leaving OPERATIONAL with the power stage on: the 0x6007 reaction (the PDOs stop: a lost connection)."""
        if self.nmt is NmtState.OPERATIONAL and self.power_on:
            self.events.append("left OPERATIONAL with the power stage on")
            self.pending_frames += self._abort_connection(emcy.COMMUNICATION, emit=True)

    def _abort_connection(self, code: int, *, emit: bool) -> list[tuple[int, bytes]]:
        """The 0x6007 abort connection option's reaction: 0 none, 1 fault ``code`` (its EMCY when ``emit``),
        2 disable voltage, 3 quick stop."""
        option = int(self.values[(ob.ABORT_CONNECTION_OPTION, 0)])
        self.events.append(f"0x6007 option {option}")
        if option == 1:
            return self.fault(code, emit=emit, register=emcy.REG_GENERIC | emcy.REG_COMMUNICATION)
        if option in (2, 3):
            self.apply_command(cia402.Command.DISABLE_VOLTAGE if option == 2 else cia402.Command.QUICK_STOP)
        return []

    def on_master_heartbeat(self, now: float) -> None:
        """The master's heartbeat came in at ``now`` [s]. After a loss whose error is gone with it (0x6007
        options 0, 2, 3; option 1's FAULT waits for a fault reset) the drive says so: EMCY 0x0000 with the
        error register clear (CiA 301: back to the error-free state), in ``pending_frames``."""
        self.master_seen = now
        if self.master_lost:
            self.master_lost = False
            if not self.fault_code:
                self.pending_frames.append(self.emcy_frame(emcy.NO_ERROR, 0))
                self.events.append("the master's heartbeat is back: EMCY error reset")

    def check_master(self, now: float) -> list[tuple[int, bytes]]:
        """Heartbeat consumer: once the consumer time has passed without the master's heartbeat, EMCY 0x8130 and
        the 0x6007 reaction (once per loss)."""
        if not self.consumer_time or not self.master_seen or now - self.master_seen < self.consumer_time:
            return []
        self.master_seen = 0.0  # monitoring restarts with the next heartbeat
        self.master_lost = True
        option = int(self.values[(ob.ABORT_CONNECTION_OPTION, 0)])
        self.events.append(f"lost the master's heartbeat; 0x6007 option {option}")
        out = [self.emcy_frame(emcy.HEARTBEAT_ERROR, emcy.REG_GENERIC | emcy.REG_COMMUNICATION)]
        return out + self._abort_connection(emcy.HEARTBEAT_ERROR, emit=False)

    # ---- CiA 402 power state machine --------------------------------------------------------------------
    @property
    def power_on(self) -> bool:
        """The power stage is on (brake released)."""
        return self.state in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE)

    def statusword(self) -> int:
        sw = cia402.STATE_BITS[self.state]
        if self.power_on or self.state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON):  # high voltage applied
            sw |= cia402.SW_VOLTAGE_ENABLED
        if self.state is State.OPERATION_ENABLED:
            sw |= cia402.SW_DRIVE_FOLLOWS
        if self.limit_active:
            sw |= cia402.SW_INTERNAL_LIMIT
        if self.fault_code == emcy.FOLLOWING_ERROR:
            sw |= cia402.SW_FOLLOWING_ERROR
        if Fault.STO in self.injected:
            sw = sw & ~self.sto.statusword_mask | self.sto.statusword_value
        return sw | cia402.SW_REMOTE

    def on_controlword(self, controlword: int) -> None:
        previous, self.controlword = self.controlword, controlword
        for _ in range(3):  # 0x0F from READY TO SWITCH ON is transition 3, then 4
            t = cia402.device_transition(self.state, controlword, previous)
            if t is None or (t.number == 16 and int(self.values[(ob.QUICK_STOP_OPTION, 0)]) < 5) or (
                    t.number == 3 and Fault.STO in self.injected):
                return
            self._enter(t)
            previous = controlword
            if t.number == 15:
                return

    def apply_command(self, command: cia402.Command) -> None:
        """Act as if ``command`` had been received (0x6007 reactions, NMT leaving OPERATIONAL)."""
        t = cia402.device_transition(self.state, command.word, 0)
        if t is not None:
            self._enter(t)

    def _enter(self, t: cia402.Transition) -> None:
        if t.number == 11:  # quick stop
            option = int(self.values[(ob.QUICK_STOP_OPTION, 0)])
            self.state = State.QUICK_STOP_ACTIVE
            self.ramp_velocity = self.velocity_now
            self.integral = self.tau  # bumpless: the velocity loop starts from the torque in force
            if option == 0:
                self._switch_on_disabled()
            self.events.append(f"transition 11: QUICK STOP ACTIVE (0x605A option {option})")
            return
        if t.number == 15:  # fault reset: the cause must be gone
            if self.fault_code and self.fault_persists():
                return
            self.fault_code = 0
            self.values[(ob.ERROR_CODE, 0)] = 0
            self.values[(ob.ERROR_REGISTER, 0)] = 0
            self.pending_frames.append(self.emcy_frame(emcy.NO_ERROR, 0))
        if t.target is State.OPERATION_ENABLED:
            self.integral = 0.0
            self.position_ff = 0.0
            self.target_applied[ob.TARGET_POSITION] = self.position_counts_now
        self.state = t.target
        self.events.append(f"transition {t.number}: {t.target.label}")

    def _switch_on_disabled(self) -> None:
        self.state = State.SWITCH_ON_DISABLED
        self.events.append(f"transition 12: {self.state.label}")

    def fault(self, code: int, emit: bool = True, register: int = emcy.REG_GENERIC) -> list[tuple[int, bytes]]:
        """Transition 13 to FAULT REACTION ACTIVE (or straight to FAULT when the power stage is off)."""
        if self.state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            return []
        self.fault_code = code
        self.values[(ob.ERROR_CODE, 0)] = code
        self.values[(ob.ERROR_REGISTER, 0)] = register
        option = int(self.values[(ob.FAULT_REACTION_OPTION, 0)])
        if self.power_on and option in (1, 2):
            self.state = State.FAULT_REACTION_ACTIVE
            self.ramp_velocity = self.velocity_now
            self.integral = self.tau
        else:
            self.state = State.FAULT
        self.events.append(f"transition 13: fault 0x{code:04X} -> {self.state.label}")
        return [self.emcy_frame(code, register)] if emit else []

    def fault_persists(self) -> bool:
        return Fault.ENCODER in self.injected and self.fault_code == emcy.INCREMENTAL_SENSOR_FAULT

    def emcy_frame(self, code: int, register: int) -> tuple[int, bytes]:
        return ob.emcy_cob(self.id), emcy.encode_emcy(code, register, b"")

    # ---- cyclic -----------------------------------------------------------------------------------------
    def set_measurement(self, q: float, dq: float) -> None:
        """The plant's state at this drive's joint (called by the emulator before loops and TPDOs)."""
        self.q = q
        self.dq = dq

    @property
    def velocity_now(self) -> float:
        return self.dq

    @property
    def position_counts_now(self) -> int:
        s = self.scaling
        return round((self.q - s.zero_offset) / s.rad_per_count)

    def on_rpdo(self, pdo: Pdo, data: bytes | bytearray) -> bool:
        """Store an RPDO's values; False for a wrong length (ignored, counted by the emulator). A synchronous
        RPDO's (transmission type <= 240) controlword and targets take effect together at the next SYNC (CiA 301),
        an event-driven one's on receipt."""
        if self.nmt is not NmtState.OPERATIONAL or pdo.codec is None:
            return True
        if len(data) < pdo.codec.size:
            return False
        values = pdo.codec.unpack_from(data)
        synchronous = pdo.transmission_type <= 240
        for key, value in zip(pdo.keys, values, strict=True):
            if key == (ob.CONTROLWORD, 0):
                if synchronous:
                    self.controlword_pending = value
                else:
                    self._apply_controlword(value)
            elif key[0] in self.target_applied:
                if synchronous:
                    self.target_pending[key[0]] = value
                elif key[0] == ob.TARGET_POSITION:
                    self._new_position_target(value)
                else:
                    self.target_applied[key[0]] = value
            elif key != (0, 0):
                self.values[key] = value
        return True

    def read_value(self, index: int, subindex: int) -> ODValue:
        """An SDO upload: the actual values (0x6064, 0x606C, 0x6077, 0x6078) sampled now, as a TPDO would."""
        if index in _LIVE:
            return self._sample((index, subindex))
        return super().read_value(index, subindex)

    def write_value(self, index: int, subindex: int, value: ODValue) -> None:
        """An SDO download; a target (0x6071, 0x60FF, 0x607A) takes effect as an event-driven RPDO's does."""
        super().write_value(index, subindex, value)
        if index == ob.TARGET_POSITION:
            self._new_position_target(int(value))
        elif index in self.target_applied:
            self.target_applied[index] = int(value)

    def _apply_controlword(self, controlword: int) -> None:
        self.values[(ob.CONTROLWORD, 0)] = controlword
        self.on_controlword(controlword)

    def on_sync(self, now: float) -> list[tuple[int, bytes]]:
        """A SYNC at ``now``: the TPDOs due (``TpdoProducer``, sampled now); then synchronous RPDO data takes
        effect, the controlword first (entering OPERATION ENABLED sets the CSP target to the position now), then
        the targets."""
        self.sync_count += 1
        frames = self.tpdo_out.on_sync(self.sync_count, now)
        if self.controlword_pending is not None:
            controlword, self.controlword_pending = self.controlword_pending, None
            self._apply_controlword(controlword)
        if self.target_pending:
            position = self.target_pending.pop(ob.TARGET_POSITION, None)
            self.target_applied.update(self.target_pending)
            self.target_pending.clear()
            if position is not None:
                self._new_position_target(position)
        return frames

    def _pack(self, pdo: Pdo) -> bytes:
        """A TPDO's payload sampled now."""
        assert pdo.codec is not None
        return pdo.codec.pack(*(self._sample(k) for k in pdo.keys))

    def build_pdos(self) -> None:
        super().build_pdos()
        self.tpdo_out.reset(self.tpdos)

    def _sample(self, key: tuple[int, int]) -> int:
        index = key[0]
        s = self.scaling
        if index == ob.STATUSWORD:
            return self.statusword()
        if index == ob.POSITION_ACTUAL:
            if self.fault_code == emcy.INCREMENTAL_SENSOR_FAULT:
                return int(self.values[(ob.POSITION_ACTUAL, 0)])
            counts = self.position_counts_now
            self.values[(ob.POSITION_ACTUAL, 0)] = counts
            return counts
        if index == ob.VELOCITY_ACTUAL:
            return round(self.velocity_now / s.rad_per_count)
        if index == ob.TORQUE_ACTUAL:
            return round(self.tau / s.nm_per_permille)
        if index == ob.CURRENT_ACTUAL:
            rated_ma = int(self.values[(ob.RATED_CURRENT, 0)])  # its own 0x6075, the unit of 0x6078 in ‰
            return round(self.tau / s.gear_ratio / s.torque_constant * 1e6 / rated_ma * s.direction)
        if index == ob.MODES_DISPLAY:
            return int(self.values[(ob.MODES_DISPLAY, 0)])
        return 0 if key == (0, 0) else int(self.values[key])

    # ---- faults -----------------------------------------------------------------------------------------
    def inject(self, fault: Fault, parameter: float = 0.0) -> list[tuple[int, bytes]]:
        """Inject a fault; returns the EMCY frame for the drive faults."""
        self.injected[fault] = parameter
        self.events.append(f"injected {fault.value}")
        if fault in FAULT_EMCY:
            code, register = FAULT_EMCY[fault]
            return self.fault(code, register=register)
        if fault is Fault.STO:
            if self.power_on or self.state is State.SWITCHED_ON:
                self._switch_on_disabled()
            return [self.emcy_frame(code, emcy.REG_GENERIC) for code in sorted(self.sto.emcy)[:1]]
        return []

    def clear(self, fault: Fault | None = None) -> None:
        """Remove one injected fault (all when None). A latched drive fault still needs a fault reset."""
        if fault is None:
            self.injected.clear()
        else:
            self.injected.pop(fault, None)
