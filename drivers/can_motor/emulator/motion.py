"""An emulated CiA-402 drive's internal motion: the torque it applies to its joint, by mode and state.

CST passes the target torque through; CSV runs a PI velocity loop (anti-windup), CSP a P position loop
over it with a velocity feed-forward from the target's change per cycle period (0x1006), checking the
following error window 0x6065; quick stop and fault reaction ramp the velocity down on 0x6085. The
torque is limited by 0x6072. The power state machine (``drive.EmulatedDrive``) owns the state this reads.
Units: drive units on the bus, SI towards the plant.
"""

from __future__ import annotations

from drivers.can_motor import emcy
from drivers.can_motor import objects as ob
from drivers.can_motor.cia402 import State
from drivers.can_motor.emulator.dictionary import DriveDictionary
from drivers.can_motor.emulator.tuning import DriveTuning
from drivers.can_motor.objects import OperatingMode
from drivers.can_motor.units import JointScaling


class DriveMotion(DriveDictionary):
    """The drive's loops and ramps, over the state that ``EmulatedDrive`` sets up and changes."""

    scaling: JointScaling
    tuning: DriveTuning
    state: State
    q: float  # the joint's state as last given by the emulator [rad], [rad/s]
    dq: float
    tau: float  # the torque in force [N·m]
    integral: float  # the velocity loop's integral term [N·m]
    ramp_velocity: float  # quick stop / fault reaction ramp reference [rad/s]
    position_ff: float  # CSP velocity feed-forward [rad/s]
    limit_active: bool
    target_applied: dict[int, int]
    pending_frames: list[tuple[int, bytes]]
    events: list[str]

    @property
    def power_on(self) -> bool:
        raise NotImplementedError

    def fault(self, code: int, emit: bool = True, register: int = emcy.REG_GENERIC) -> list[tuple[int, bytes]]:
        raise NotImplementedError

    def _switch_on_disabled(self) -> None:
        raise NotImplementedError

    def motor_torque(self, q: float, dq: float, dt: float) -> float:
        """The joint torque [N·m] this drive applies over the next ``dt`` [s] (0 with the power off).

        Runs the drive's internal loops and ramps; may change state (ramp finished, following error).
        """
        self.q, self.dq = q, dq
        s = self.scaling
        limit = int(self.values[(ob.MAX_TORQUE, 0)]) * abs(s.nm_per_permille)
        tau = 0.0
        if self.state is State.OPERATION_ENABLED:
            mode = int(self.values[(ob.MODES_OF_OPERATION, 0)])
            if mode == OperatingMode.CST:
                tau = self.target_applied[ob.TARGET_TORQUE] * s.nm_per_permille
            elif mode == OperatingMode.CSV:
                tau = self._velocity_loop(self.target_applied[ob.TARGET_VELOCITY] * s.rad_per_count, dt, limit)
            elif mode == OperatingMode.CSP:
                tau = self._position_loop(dt, limit)
        elif self.state in (State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE):
            tau = self._ramp(dt, limit)
        self.limit_active = abs(tau) > limit
        self.tau = max(-limit, min(limit, tau)) if self.power_on else 0.0
        return self.tau

    def _velocity_loop(self, v_ref: float, dt: float, limit: float) -> float:
        error = v_ref - self.dq
        tau = self.tuning.kv * error + self.integral
        if abs(tau) < limit:  # anti-windup: integrate only while unsaturated
            self.integral += self.tuning.ki * error * dt
        return tau

    def _position_loop(self, dt: float, limit: float) -> float:
        s = self.scaling
        target = s.zero_offset + self.target_applied[ob.TARGET_POSITION] * s.rad_per_count
        error = target - self.q
        window = int(self.values[(ob.FOLLOWING_ERROR_WINDOW, 0)])
        if window != 0xFFFFFFFF and abs(error) > window * abs(s.rad_per_count):
            self.pending_frames.extend(self.fault(emcy.FOLLOWING_ERROR, register=emcy.REG_GENERIC | emcy.REG_PROFILE))
            return 0.0
        return self._velocity_loop(self.tuning.kp * error + self.position_ff, dt, limit)

    def _new_position_target(self, counts: int) -> None:
        """Velocity feed-forward: the target's change over one cycle period."""
        period = self.sync_period
        old = self.target_applied[ob.TARGET_POSITION]
        self.position_ff = (counts - old) * self.scaling.rad_per_count / period if period > 0 else 0.0
        self.target_applied[ob.TARGET_POSITION] = counts

    def _ramp(self, dt: float, limit: float) -> float:
        decel = int(self.values[(ob.QUICK_STOP_DECELERATION, 0)]) * abs(self.scaling.rad_per_count)
        step = decel * dt
        v = self.ramp_velocity
        self.ramp_velocity = 0.0 if abs(v) <= step else v - step * (1 if v > 0 else -1)
        tau = self._velocity_loop(self.ramp_velocity, dt, limit)
        if self.ramp_velocity == 0.0 and abs(self.dq) < max(step, 1e-3):
            if self.state is State.FAULT_REACTION_ACTIVE:
                self.state = State.FAULT
                self.events.append("transition 14: FAULT")
            elif int(self.values[(ob.QUICK_STOP_OPTION, 0)]) < 5:
                self._switch_on_disabled()
        return tau

    @property
    def sync_period(self) -> float:
        return int(self.values[(ob.COMM_CYCLE_PERIOD, 0)]) / 1e6
