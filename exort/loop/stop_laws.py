"""The stop laws the safety supervisor commands (IEC 60204-1 stop categories 0, 1 and 2).

- Category 2: a jerk-limited Ruckig deceleration to rest within ``stop_time``, then a gravity-compensated
  hold at the stop pose. The arm never drops.
- Category 1: the same deceleration, then ``braking`` (torque off, brakes engaged).
- Category 0: ``braking`` at once.

The torque is computed-torque-like with the nominal model, τ = g(q) + M(q₀) q̈_r + friction(q̇_r)
+ K_p (q_r − q) + K_d (q̇_r − q̇), with K_p = M_ii ω² and K_d = 2ζω M_ii per joint. The hold yields to a
push beyond ``yield_fraction`` of the peak torque (the stop pose follows the arm). docs/safety.md ("Stop
laws") gives the derivation, the yielding hold and the fallbacks.

Units: SI (rad, rad/s, N·m, s). Real-time: ``begin`` runs one to a few Ruckig calculations (tens of µs)
and one CRBA; ``update`` samples the profile at the time since the stop began (late cycles do not stretch
the stop) and runs one RNEA gravity pass. Nothing raises for a bad value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ruckig import ControlInterface, InputParameter, Result, Ruckig, RuckigError, Trajectory

from exort.model import RobotModel
from hal.types import FloatArray, JointState


@dataclass(frozen=True)
class StopSettings:
    """Parameters of the stop laws.

    Attributes:
        stop_time: the deceleration brings the velocity to zero within this time [s].
        plan_fraction: the Ruckig profile ends by plan_fraction × stop_time (the rest lets the PD settle).
        max_acceleration: deceleration limit per joint [rad/s²] (scaled up when the stop time needs it).
        max_jerk: jerk limit per joint [rad/s³].
        hold_bandwidth_hz: bandwidth of the hold PD [Hz].
        damping_ratio: damping ratio of the hold PD.
        yield_fraction: the hold's restoring (position) torque K_p e is bounded by this fraction of the peak
            torque; the damping term K_d ė is not (it resists a fast push in proportion to its speed).
    """

    stop_time: float = 0.3
    plan_fraction: float = 0.8
    max_acceleration: tuple[float, ...] | float = 10.0
    max_jerk: tuple[float, ...] | float = 200.0
    hold_bandwidth_hz: float = 8.0
    damping_ratio: float = 1.0
    yield_fraction: float = 0.25

    def __post_init__(self) -> None:
        if not self.stop_time > 0:
            raise ValueError(f"stop_time must be > 0, got {self.stop_time}")
        if not 0 < self.plan_fraction <= 1:
            raise ValueError(f"plan_fraction must be in (0, 1], got {self.plan_fraction}")
        if not (self.hold_bandwidth_hz > 0 and self.damping_ratio > 0):
            raise ValueError("hold_bandwidth_hz and damping_ratio must be > 0")
        if not 0 < self.yield_fraction <= 1:
            raise ValueError(f"yield_fraction must be in (0, 1], got {self.yield_fraction}")


class RuckigStopLaw:
    """Category 0/1/2 stop and hold for ``robot`` (the ``safety.verdict.StopLaw`` protocol).

    Args:
        robot: the nominal model (gravity, mass matrix).
        period_s: the control period [s].
        settings: see ``StopSettings``.

    Attributes:
        category: the running stop's category (-1 before the first ``begin``).
        stop_pose: the pose held after the deceleration [rad].
        plan_duration: the planned deceleration time [s].
        plan_ok: False when Ruckig refused the input and the law holds the pose where it began.
    """

    def __init__(self, robot: RobotModel, period_s: float, settings: StopSettings | None = None) -> None:
        self.robot = robot
        self.n = robot.n
        self.dt = float(period_s)
        self.settings = settings or StopSettings()
        s = self.settings
        n = self.n
        self.max_acceleration = np.broadcast_to(np.asarray(s.max_acceleration, dtype=float), (n,)).copy()
        self.max_jerk = np.broadcast_to(np.asarray(s.max_jerk, dtype=float), (n,)).copy()
        if not ((self.max_acceleration > 0).all() and (self.max_jerk > 0).all()):
            raise ValueError("max_acceleration and max_jerk must be > 0 for every joint")
        self._omega = 2.0 * np.pi * s.hold_bandwidth_hz
        self._otg = Ruckig(n)
        self._inp = InputParameter(n)
        self._inp.control_interface = ControlInterface.Velocity
        self._inp.max_velocity = [1e3] * n
        self._traj = Trajectory(n)
        self.category = -1
        self.stop_pose = np.zeros(n)
        self.plan_duration = 0.0
        self.plan_ok = True
        self._t = 0.0  # the earliest time into the stop the next update samples [s]
        self._t0_ns = 0  # the stamp of the state the stop began from [ns]
        self._settled = True
        self._braking = True
        self._M0 = np.eye(n)
        self._kp = np.zeros(n)
        self._kd = np.zeros(n)
        self._e_max = np.zeros(n)
        self._err = np.zeros(n)
        self._zeros = np.zeros(n)

    # ---- protocol ----------------------------------------------------------------------------------------
    @property
    def settled(self) -> bool:
        """The deceleration is over (holding, or braked)."""
        return self._settled

    @property
    def braking(self) -> bool:
        """The command must be torque off with the brakes engaged."""
        return self._braking

    def begin(self, state: JointState, category: int) -> None:
        """Start a stop of ``category`` (0, 1, 2) from the measured state."""
        self.category = int(category)
        self._t = 0.0
        self._t0_ns = state.stamp_ns
        if self.category == 0:
            self._settled, self._braking = True, True
            self.stop_pose = np.array(state.q, dtype=float)
            self.plan_duration = 0.0
            return
        self._settled, self._braking = False, False
        q = np.array(state.q, dtype=float)
        self._M0 = self.robot.mass_matrix(q)
        m = np.diag(self._M0)
        self._kp = m * self._omega**2
        self._kd = 2.0 * self.settings.damping_ratio * self._omega * m
        self._e_max = self.settings.yield_fraction * self.robot.torque_peak / self._kp
        self._plan(q, np.array(state.dq, dtype=float))

    def escalate(self, category: int) -> None:
        """Make the running stop more severe (category 0: brake now; 1: brake once at rest)."""
        if category >= self.category:
            return
        self.category = int(category)
        if category == 0 or self._settled:
            self._settled, self._braking = True, True

    def update(self, state: JointState) -> FloatArray:
        """The torque for this cycle [N·m] (zeros while braking), from the profile at the time of ``state``
        since the stop began (its stamp; at least one period after the previous update's)."""
        if self._braking:
            return self._zeros
        t = max(self._t, (state.stamp_ns - self._t0_ns) * 1e-9)
        if t < self.plan_duration:
            p, v, a = self._traj.at_time(t)
            q_r, dq_r, ddq_r = np.asarray(p), np.asarray(v), np.asarray(a)
        else:
            q_r, dq_r, ddq_r = self.stop_pose, self._zeros, self._zeros
            if not self._settled:
                self._settled = True
                if self.category == 1:
                    self._braking = True
                    return self._zeros
        self._t = t + self.dt
        q, dq = state.q, state.dq
        err = self._err
        np.subtract(q_r, q, out=err)
        if (np.absolute(err) > self._e_max).any():  # pushed away: bounded resistance, the pose follows
            np.clip(err, -self._e_max, self._e_max, out=err)
            if self._settled:
                np.add(q, err, out=self.stop_pose)
        r = self.robot
        friction = r.viscous_friction * dq_r + r.coulomb_friction * np.tanh(dq_r / r.coulomb_velocity)
        return np.asarray(r.gravity(q) + self._M0 @ ddq_r + friction + self._kp * err + self._kd * (dq_r - dq))

    # ---- planning ------------------------------------------------------------------------------------------
    def _plan(self, q: FloatArray, dq: FloatArray) -> None:
        """Plan the deceleration to rest within plan_fraction × stop_time; set stop_pose and plan_duration."""
        inp = self._inp
        inp.current_position = q.tolist()
        inp.current_velocity = dq.tolist()
        inp.current_acceleration = [0.0] * self.n
        inp.target_velocity = [0.0] * self.n
        inp.target_acceleration = [0.0] * self.n
        budget = self.settings.plan_fraction * self.settings.stop_time
        scale = 1.0
        for _ in range(6):
            inp.max_acceleration = (self.max_acceleration * scale).tolist()
            inp.max_jerk = (self.max_jerk * scale * scale).tolist()
            try:
                result = self._otg.calculate(inp, self._traj)
            except (RuckigError, ValueError):  # a non-finite input, or a result code the binding cannot map
                break  # (-101 for a finite but absurd velocity, e.g. 1e5 rad/s from a sensor glitch)
            if result not in (Result.Working, Result.Finished):
                break
            duration = float(self._traj.duration)
            if duration <= budget:
                self.plan_ok = True
                self.plan_duration = duration
                p, _, _ = self._traj.at_time(duration)
                self.stop_pose = np.asarray(p, dtype=float)
                return
            scale *= 1.05 * duration / budget
        # Ruckig refused (or could not meet the time): hold where the stop began; the PD damps the motion
        self.plan_ok = False
        self.plan_duration = 0.0
        self.stop_pose = q.copy()
