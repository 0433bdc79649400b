"""The command limiter: the last thing between any torque law and the actuators.

Every cycle, whatever produced ``tau`` (the controller or the stop law), the limiter writes

    τ_w = clamp(τ, max(τ_prev − ṙ·dt, −c), min(τ_prev + ṙ·dt, c))

so that |τ_w| ≤ c ≤ τ_peak and |τ_w − τ_prev| ≤ ṙ·dt per joint, where ṙ is the torque-rate limit and c the
torque ceiling. A non-finite entry anywhere turns the whole command into torque off with the brakes
engaged (and the next command ramps up from zero again). It is independent of the controller: it keeps
its own copy of the last written torque.

Thermal fold-back (i²t, as a drive does): A_i ← max(0, A_i + (τ_w,i² − τ_c,i²)·dt). When A_i reaches the
joint's budget ((τ_peak² − τ_c²)·t_peak) the ceiling of joint i folds back to τ_c until A_i has fallen to
half the budget. After a late cycle the supervisor adds the time the drive held the last command beyond
one period (``held``). The ceiling itself moves at most ṙ·dt per cycle, so a fold-back never breaks the
torque-rate bound.

A brake command (``JointCommand.brake``) is torque off: its values are zeros and the rate bound does not
apply to the switch-off itself (that is what stop categories 0 and 1 are).

Real-time safe: preallocated buffers, no exceptions. ``limit`` makes one pass over the joints' Python
floats (for n = 5 half the cost of the dozen numpy calls it replaces; the same float64 operations in the
same order, so the same bits) and writes ``last`` and the i²t accumulators back in place; the rarer paths
(brake, a late cycle, a fold-back) use a few numpy ufuncs. The returned ``JointCommand`` objects are
reused: they are valid until the next call; the running command's values are ``last`` itself.
"""

from __future__ import annotations

import struct

import numpy as np

from hal.types import FloatArray, JointCommand
from safety.limits import LimitSet

# the brake path's ufuncs as module globals: one lookup where ``np.`` costs two (about 16-27 ns a call)
_subtract, _add, _multiply, _maximum = np.subtract, np.add, np.multiply, np.maximum


class CommandLimiter:
    """Hard clamp of torque and torque rate, with i²t fold-back. See the module docstring.

    Args:
        limits: the joints' limits.
        period_s: the control period dt [s].
    """

    def __init__(self, limits: LimitSet, period_s: float) -> None:
        n = limits.n
        self.n = n
        self.dt = float(period_s)
        self.peak = limits.torque_peak.copy()
        self.continuous = limits.torque_continuous.copy()
        self.rate_step = limits.torque_rate_max * self.dt  # ṙ·dt [N·m per cycle]
        self.budget = limits.thermal_budget.copy()
        self._cont_sq = self.continuous**2
        self._cont_sq_dt = self._cont_sq * self.dt
        self.ceiling = self.peak.copy()
        self._max_rise = (self.peak**2 - self.continuous**2) * self.dt
        self._check_in = 0
        self._any_folded = False
        self._ceiling_target = self.peak.copy()
        self._ceiling_moving = False
        self.thermal = np.zeros(n)  # the i²t accumulators A [N²·m²·s]
        self.folded = np.zeros(n, dtype=bool)
        self.fold_onset = False  # True in the cycle a joint's fold-back engaged
        self.last = np.zeros(n)  # the last torque written [N·m] (zero after a brake command)
        self._tmp = np.zeros(n)
        self._zero = np.zeros(n)  # the i²t floor
        self._dt_vec = np.full(n, self.dt)  # dt as a vector: array-array ufuncs are cheaper, same bits
        # the per-joint constants of ``limit``'s pass, as Python floats
        self._joints = range(n)
        self._rate_steps = self.rate_step.tolist()
        self._cont_sq_dts = self._cont_sq_dt.tolist()
        # its write-back: n native float64s into the arrays' own bytes (a quarter cheaper than ``array[:] = list``)
        self._store = struct.Struct(f"={n}d").pack_into
        self._last_bytes = self.last.data.cast("B")
        self._thermal_bytes = self.thermal.data.cast("B")
        self.command = JointCommand(self.last)  # the running command: its values are the last torque written
        self.brake_command = JointCommand.torque_off(n)

    def reset(self) -> None:
        """Forget the last command (next ramps from zero) and cool the thermal model. Start-up only."""
        self.last[:] = 0.0
        self.thermal[:] = 0.0
        self.folded[:] = False
        self._any_folded = False
        self._check_in = 0
        self.ceiling[:] = self.peak
        self._ceiling_target[:] = self.peak
        self._ceiling_moving = False

    def brake(self) -> JointCommand:
        """Torque off with the brakes engaged. The next torque command ramps up from zero."""
        self.last[:] = 0.0
        self._thermal_update(self.last)
        return self.brake_command

    def limit(self, tau: FloatArray) -> JointCommand:
        """The command to write for the requested ``tau`` [N·m]: clamped, rate-limited, NaN -> brake.

        τ_w = clamp(τ_prev + clamp(τ − τ_prev, ±ṙ·dt), ±c) and A ← max(0, A + ((τ_w·τ_w)·dt − τ_c²·dt)) per
        joint, into ``last`` and ``thermal`` in place; then the budget comparison when it is due.
        """
        requested = tau.tolist()
        for x in requested:
            if x - x != 0.0:  # NaN or ±inf
                return self.brake()
        if self._ceiling_moving:
            self._move_ceiling()
        last, thermal = self.last, self.thermal
        written, heat, ceiling = last.tolist(), thermal.tolist(), self.ceiling.tolist()
        steps, cont, dt = self._rate_steps, self._cont_sq_dts, self.dt
        for i in self._joints:
            prev, step, c = written[i], steps[i], ceiling[i]
            d = requested[i] - prev
            if d > step:
                d = step
            elif d < -step:
                d = -step
            w = prev + d
            if w > c:
                w = c
            elif w < -c:
                w = -c
            written[i] = w
            a = heat[i] + (w * w * dt - cont[i])
            heat[i] = a if a > 0.0 else 0.0
        self._store(self._last_bytes, 0, *written)
        self._store(self._thermal_bytes, 0, *heat)
        self._thermal_due()
        return self.command

    def held(self, periods: float) -> None:
        """The last command stayed on the actuators ``periods`` control periods longer than the one period
        already counted (a late cycle: the loop wrote nothing in between, the drive kept the torque): add
        that time's i²t, A ← max(0, A + (τ_prev² − τ_c²)·periods·dt), and compare with the budget at once, so
        ``fold_onset`` also reports a crossing during the gap. Real-time safe (a few ufuncs on late cycles).
        """
        onset = self.fold_onset
        t = self._tmp
        np.multiply(self.last, self.last, out=t)
        t -= self._cont_sq
        t *= periods * self.dt
        self.thermal += t
        np.maximum(self.thermal, self._zero, out=self.thermal)
        self._fold_check()
        self.fold_onset = self.fold_onset or onset

    # ---- internals -------------------------------------------------------------------------------------
    def _thermal_update(self, written: FloatArray) -> None:
        """``limit``'s i²t update in numpy ufuncs (the same operations, for ``brake``), then ``_thermal_due``."""
        t, thermal = self._tmp, self.thermal
        _multiply(written, written, t)
        _multiply(t, self._dt_vec, t)
        _subtract(t, self._cont_sq_dt, t)
        _add(thermal, t, thermal)
        _maximum(thermal, self._zero, out=thermal)
        self._thermal_due()

    def _thermal_due(self) -> None:
        """After an i²t update: the budget comparison only when a crossing is possible.

        Every cycle A_i rises by at most (τ_peak,i² − τ_c,i²)·dt, so after a check with headroom H_i no
        joint can reach its budget for ⌊min_i H_i / rise_i⌋ − 1 cycles: the comparison is skipped for
        those (exact, not approximate).
        """
        self.fold_onset = False
        if self._check_in > 0 and not self._any_folded:
            self._check_in -= 1
            return
        self._fold_check()

    def _fold_check(self) -> None:
        """Compare A with the budget: fold back on a crossing (``fold_onset``), recover once cooled."""
        hot = self.thermal >= self.budget
        onset = hot & ~self.folded
        cooled = self.folded & (self.thermal <= 0.5 * self.budget)
        if onset.any() or cooled.any():
            self.fold_onset = bool(onset.any())
            self.folded |= onset
            self.folded &= ~cooled
            self._any_folded = bool(self.folded.any())
            np.copyto(self._ceiling_target, np.where(self.folded, self.continuous, self.peak))
            self._ceiling_moving = True
        headroom = float(np.min((self.budget - self.thermal) / self._max_rise))
        self._check_in = max(0, int(headroom) - 1)

    def _move_ceiling(self) -> None:
        """Move the ceiling toward its target by at most ṙ·dt (keeps the clamp interval non-empty)."""
        np.clip(self._ceiling_target, self.ceiling - self.rate_step, self.ceiling + self.rate_step,
                out=self.ceiling)
        self._ceiling_moving = not np.array_equal(self.ceiling, self._ceiling_target)
