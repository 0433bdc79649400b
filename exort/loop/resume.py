"""Resuming a paused or stopped session: a Ruckig move from where the arm is back onto the reference.

When RUNNING is entered again (after a pause, or a reset and re-arm), the session reference is still
where it was frozen when the loop left CONTROL: a moving state (q_d, q̇_d, q̈_d). ``CatchUp`` plans one
jerk-limited move from the measured state at rest to exactly that state, with the patient's limits,
and plays it; when it ends, the session reference continues from the state it was frozen in, so the
handover is continuous up to acceleration and the session itself loses nothing but time.

Ruckig's ``calculate`` runs once at ``begin`` (tens of µs); ``next`` samples the trajectory. The jerk of
the reference (the DSMC needs it) is the difference of successive accelerations.
"""

from __future__ import annotations

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from exort.trajectory.reference import Reference
from hal.types import FloatArray

#: a target over the limits (by rounding, as a session's own samples can be) raises them to itself, times
#: this: Ruckig needs the target within its limits, and any more would let the catch-up exceed the target's
RAISED_MARGIN = 1.0 + 1e-9


class CatchUp:
    """One catch-up move for n joints. ``begin`` plans it; ``next`` plays it until ``done``.

    Args:
        n: number of joints.
        velocity, acceleration, jerk: per-joint limits of the move [rad/s, rad/s², rad/s³].
    """

    def __init__(self, n: int, velocity: FloatArray, acceleration: FloatArray, jerk: FloatArray) -> None:
        self.n = n
        self._limits = [np.asarray(x, dtype=float) for x in (velocity, acceleration, jerk)]
        self._otg = Ruckig(n)
        self._inp = InputParameter(n)
        self._traj = Trajectory(n)
        self._t = 0.0
        self._a_prev = np.zeros(n)
        self.duration = 0.0
        self.done = True
        self.ok = True

    def begin(self, q: FloatArray, dq: FloatArray, target: Reference) -> bool:
        """Plan the move from (q, q̇, q̈ = 0) to ``target``'s state. False (and done) if Ruckig refuses it or
        cannot take it (a non-finite or absurd state); never raises."""
        inp = self._inp
        inp.current_position = np.asarray(q, dtype=float).tolist()
        inp.current_velocity = np.asarray(dq, dtype=float).tolist()
        inp.current_acceleration = [0.0] * self.n
        inp.target_position = target.q.tolist()
        inp.target_velocity = target.dq.tolist()
        inp.target_acceleration = target.ddq.tolist()
        # a target moving faster than the limits would be unreachable: only there are they raised, to the
        # target's own; a target within them (a session's) keeps them exactly, since Ruckig uses all it is given
        v, a = np.abs(target.dq), np.abs(target.ddq)
        inp.max_velocity = np.where(v > self._limits[0], v * RAISED_MARGIN, self._limits[0]).tolist()
        inp.max_acceleration = np.where(a > self._limits[1], a * RAISED_MARGIN, self._limits[1]).tolist()
        inp.max_jerk = self._limits[2].tolist()
        try:
            result = self._otg.calculate(inp, self._traj)
        except (RuckigError, ValueError):  # a non-finite or absurd state (or a code the binding cannot map)
            result = Result.Error
        self._t = 0.0
        self._a_prev = np.zeros(self.n)
        self.ok = result in (Result.Working, Result.Finished)
        self.duration = float(self._traj.duration) if self.ok else 0.0
        self.done = not self.ok or self.duration <= 0.0
        return self.ok

    def next(self, dt: float) -> Reference:
        """The reference ``dt`` [s] further along the move (``done`` once it has ended)."""
        self._t = min(self._t + dt, self.duration)
        p, v, a = self._traj.at_time(self._t)
        acc = np.asarray(a, dtype=float)
        jerk = (acc - self._a_prev) / dt if dt > 0 else np.zeros(self.n)
        self._a_prev = acc
        if self._t >= self.duration:
            self.done = True
        return Reference(np.asarray(p, dtype=float), np.asarray(v, dtype=float), acc, jerk)
