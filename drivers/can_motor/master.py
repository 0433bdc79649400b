"""``CanMotorInterface``: N CiA-402 drives on one python-can bus behind the hal joint interface.

A thin facade over one object per CANopen service, each with its own state: ``link.BusLink`` (the bus,
counters, events), ``heartbeat.NodeWatcher`` (heartbeats, EMCY, e-stop, the master's heartbeat),
``cyclic.CyclicExchange`` (SYNC, TPDOs, RPDOs), ``power.PowerControl`` (CiA-402 controlwords, enable
sequence, power-down) and ``bringup.BringUp`` (NMT, SDO configuration). The operator's manual, with the
bring-up steps and what each status flag means, is docs/can-driver.md.

Units: SI at this interface (rad, rad/s, N·m; stamps in ns of the time base, or cycles × period in
lockstep), drive units only inside the services. Real-time rules: ``_read()`` and ``_write()`` run on
the control thread only, allocate little (preallocated buffers, precompiled formats) and report problems
as status values (``JointState.status``, ``WriteStatus``), never as exceptions; the one exception is a
programming error, a command in a mode the drives do not run (``ValueError``). Bring-up and shutdown
block and raise ``CommunicationError`` naming the node and the step.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import ClassVar

import can

from drivers.can_motor.bringup import BringUp
from drivers.can_motor.bus_state import BusMonitor
from drivers.can_motor.capture import CanCapture
from drivers.can_motor.cia402 import State
from drivers.can_motor.config import DeployConfig
from drivers.can_motor.cyclic import Clock, CyclicExchange
from drivers.can_motor.heartbeat import NodeWatcher
from drivers.can_motor.link import BusCycleStats, BusLink, DriveEvent
from drivers.can_motor.objects import OperatingMode
from drivers.can_motor.power import PowerControl
from drivers.can_motor.timebase import HOST_TIME, TimeBase
from drivers.can_motor.units import UnitTable
from hal.errors import ConfigError
from hal.interface import JointInterface
from hal.types import CommandMode, JointCommand, JointState, JointStatus, WriteStatus

__all__ = ["BusCycleStats", "CanMotorInterface", "Clock", "DriveEvent"]

_DRIVE_FAULT = int(JointStatus.DRIVE_FAULT)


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
        timebase: the time every timeout and deadline runs on: the host's monotonic clock, or a
            ``timebase.SimulatedTime`` shared with emulated drives (``DriveEmulator.master_bus()``).
    """

    supported_modes: ClassVar[frozenset[CommandMode]] = frozenset(CommandMode)

    def __init__(self, config: DeployConfig, joint_names: list[str] | None = None, *, clock: Clock = "wall",
                 bus: can.BusABC | None = None, deadline_s: float | None = None,
                 on_estop: Callable[[bool], None] | None = None, can_log: str | Path | None = None,
                 timebase: TimeBase = HOST_TIME) -> None:
        names = config.joint_names if joint_names is None else list(joint_names)
        if names != config.joint_names:
            raise ConfigError(f"the deploy config's joints {config.joint_names} differ from the robot's {names}",
                              file=config.source or None, key="drives")
        if clock not in ("wall", "lockstep"):
            raise ValueError(f"clock must be 'wall' or 'lockstep', not {clock!r}")
        super().__init__(names)
        self.joint_torque_sensor = [d.joint_torque_sensor for d in config.drives]
        self.config = config
        self.clock: Clock = clock
        self.mode: OperatingMode = config.mode
        self.command_mode = self.mode.command_mode
        self.period_s = config.period_s
        self.deadline_s = config.timeouts.tpdo_deadline * self.period_s if deadline_s is None else deadline_s
        self.can_log = can_log
        self._own_bus = bus is None
        self.link = BusLink(bus, str(config.source or ""), timebase)
        self.heartbeat = NodeWatcher(config, self.link, on_estop, timebase)
        self.cyclic = CyclicExchange(config, self.link, self.heartbeat.handlers, self.heartbeat.beat_if_due,
                                     deadline_s=self.deadline_s, clock=clock, timebase=timebase)
        self.power = PowerControl(config, self.link, self.heartbeat.watch)
        self.bringup = BringUp(config, self.link, self.heartbeat, self.cyclic.on_frame, can_log)
        self.state = JointState.zeros(self.n)

    # ---- the services' state, as attributes of the interface -----------------------------------------------
    @property
    def bus(self) -> can.BusABC | None:
        return self.link.bus

    @property
    def stats(self) -> BusCycleStats:
        return self.link.stats

    @property
    def bus_monitor(self) -> BusMonitor:
        return self.link.monitor

    @property
    def events(self) -> deque[DriveEvent]:
        return self.link.events

    @property
    def units(self) -> UnitTable:
        return self.cyclic.units

    @property
    def capture(self) -> CanCapture | None:
        return self.bringup.capture

    @property
    def estop_pressed(self) -> bool:
        return self.heartbeat.estop_pressed

    @property
    def on_estop(self) -> Callable[[bool], None] | None:
        return self.heartbeat.on_estop

    @on_estop.setter
    def on_estop(self, callback: Callable[[bool], None] | None) -> None:
        self.heartbeat.on_estop = callback

    # ---- lifecycle -------------------------------------------------------------------------------------------
    def _configure(self) -> None:
        self.bringup.configure()
        self.cyclic.units = UnitTable.of(self.bringup.scalings())  # a drive's own 0x6076 where the config says so
        if self.config.bus.sync == "kernel":
            self.cyclic.start_kernel_sync()
        self.cyclic.exchange()  # the drives' first TPDOs after start, then a read from a clean sample
        self.cyclic.have_sample = False
        self._read()

    def _activate(self) -> None:
        """The enable sequence up to SWITCHED ON (``PowerControl.enable``); enable operation goes out with the
        first command, so that a drive releases its brake together with the first real torque."""
        self.power.enable(self._read, self._send_hold)
        self.heartbeat.stop_keeper()
        self.heartbeat.beat_at_next_cycle()

    def _deactivate(self) -> None:
        """Torque off with brakes (``PowerControl.power_down``), the keeper sending the master's heartbeat."""
        self.heartbeat.start_keeper()
        self.power.power_down(self._read, self._send_hold)

    def _shutdown(self) -> None:
        """Leave the bus cleanly, every step even when one raises (the first failure is raised after): the
        kernel's SYNC stopped (``bus.sync: kernel``; the master's own stops with the loop), the drives'
        heartbeat consumers off while the master's heartbeat still goes, NMT pre-operational, the heartbeat
        stopped, the capture closed after the last frame sent, the bus closed."""
        failure: BaseException | None = None
        for step in (self.cyclic.stop_kernel_sync, self.bringup.disarm_consumers, self.bringup.leave_operational,
                     self.heartbeat.stop_keeper, self.bringup.stop_capture, self._close_bus):
            try:
                step()
            except Exception as exc:  # the later steps still run
                failure = failure or exc
        if failure is not None:
            raise failure

    def _close_bus(self) -> None:
        if self.link.bus is not None:
            if self._own_bus:
                self.link.bus.shutdown()
            self.link.bus = None

    # ---- the cycle -------------------------------------------------------------------------------------------
    def _read(self) -> JointState:
        cyclic = self.cyclic
        got = cyclic.exchange()
        now = self.link.time.now()
        stats = self.link.stats
        stats.cycles += 1
        flags = cyclic.stale_flags(got)
        statuswords = cyclic.decode()
        self.heartbeat.flag(flags, now)
        self.power.observe(statuswords, flags, now)
        self.state = cyclic.joint_state(flags, stats.cycles)
        return self.state

    def _write(self, command: JointCommand) -> WriteStatus:
        if command.brake:  # a drive in FAULT with a reset asked gets the edge (15: its power stage stays off)
            self.power.brake_words()
            targets = self.cyclic.hold_targets()
        else:
            if command.mode is not self.command_mode:
                raise ValueError(f"this interface drives its joints in {self.mode.name} "
                                 f"({self.command_mode.value} commands), not {command.mode.value}")
            self.power.run_words()
            targets = self.cyclic.targets_from(command.values)
        ok = self.cyclic.send_rpdos(self.power.controlword, targets)
        self.power.sent()
        return WriteStatus.OK if ok else WriteStatus.DRIVER_ERROR

    def _send_hold(self) -> bool:
        ok = self.cyclic.send_rpdos(self.power.controlword, self.cyclic.hold_targets())
        self.power.sent()
        return ok

    # ---- operator actions (not real-time) --------------------------------------------------------------------
    def reset_faults(self) -> int:
        """Ask every drive in FAULT for one fault reset (one rising edge of controlword bit 7) at the next
        writes, with or without ``brake`` (the reset leads to SWITCH ON DISABLED: the power stage stays off).
        A drive that refuses it (its cause persists) stays in FAULT until the next call, also once the cause
        has gone. A rebooted drive stays COMM_LOST (``persisting``). Returns how many drives were asked. Any
        thread (sets flags the cyclic path reads)."""
        return self.power.reset_faults()

    def persisting(self) -> list[str]:
        """What no reset clears, each named for the operator: a drive that rebooted since bring-up (it runs its
        power-on defaults, COMM_LOST and never enabled until the next ``configure()``). Any thread."""
        return self.heartbeat.persisting()

    def last_sync_ns(self) -> int:
        """When the SYNC of the latest cycle came, on the time base [ns]: the scheduler's release under policy
        ``sync`` (with ``bus.sync: kernel``). Real-time safe."""
        return round(self.cyclic.sync_at * 1e9)

    @property
    def faulted(self) -> bool:
        """True while a drive is in FAULT or reports DRIVE_FAULT (e.g. an EMCY not yet reset), as last read."""
        return any(s is State.FAULT for s in self.power.states) or bool((self.state.status & _DRIVE_FAULT).any())

    def drive_states(self) -> dict[str, str]:
        """Joint → CiA-402 state name, as last read."""
        return {name: (s.label if s is not None else "unknown")
                for name, s in zip(self.joint_names, self.power.states, strict=True)}

    def summary(self) -> dict[str, object]:
        """Counters and recent events for a session summary."""
        s = self.link.stats
        return {
            "cycles": s.cycles, "missed_tpdos": s.missed_tpdos, "missed_cycles": s.missed_cycles,
            "late_tpdos": s.late_tpdos, "malformed_frames": s.malformed, "unknown_frames": s.unknown,
            "error_frames": s.error_frames, "send_failures": s.send_failures, "receive_failures": s.receive_failures,
            "max_tpdo_wait_ms": round(s.max_wait_s * 1e3, 3), "late_syncs": s.late_syncs,
            "missed_syncs": s.missed_syncs, "bus_state": self.link.monitor.state.name,
            "worst_bus_state": self.link.monitor.worst.name, "drive_states": self.drive_states(),
            "rated_current_ma": {d.joint: self.bringup.rated_current_ma[d.node_id] for d in self.config.drives
                                 if d.node_id in self.bringup.rated_current_ma},
            "events": [f"{e.kind}: {e.text}" for e in self.link.events],
        }
