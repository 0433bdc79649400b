"""The research runs' supervisor: the pass-through supervisor with its running ``limit`` compiled.

``ResearchGuard`` is ``safety.pass_through.PassThroughSupervisor`` with a divergence bound; only the cycle
that nothing stops (running, a finite torque, a finite state within the bound) takes a different road:
``clamp_within``, one compiled call in place of about ten numpy calls. Whatever that call does not pass
(a stop, a missing or non-finite torque, divergence) goes to the pass-through's own ``limit``, so every
outcome, message and command is the pass-through's. ``safety`` stays numpy-only (DESIGN.md); this piece
is swapped in at assembly by ``exort.research.simulate``.

``clamp_within`` computes what the pass-through computes, element by element in the same order, IEEE double
without fast-math: the pose copy, |q − q_d| ≤ bound (False for NaN), the finiteness of τ and q̇, and
max(min(τ, peak), −peak) with numpy's minimum and maximum. Explicit signature: compiled (or loaded from
numba's cache) at import, never in the loop. Real-time safe: no allocation, no exception. The inputs (τ, q, q̇,
q_d) are float64 (n,) vectors of any stride, as DESIGN.md has every state and command vector.

Units: τ and peak [N·m], q and q_d [rad], q̇ [rad/s], the bound [rad].
"""

from __future__ import annotations

import math

import numpy as np
from numba import boolean, float64, njit

from hal.types import FloatArray, JointCommand
from safety.pass_through import PassThroughSupervisor

_V = float64[::1]
_A = float64[:]  # the loop's inputs: any stride


@njit(boolean(_A, _A, _A, _A, _V, _V, _V, float64, _V), cache=True, nogil=True)
def clamp_within(tau: FloatArray, q: FloatArray, dq: FloatArray, q_ref: FloatArray, pose: FloatArray,
                 peak: FloatArray, neg_peak: FloatArray, bound: float, out: FloatArray) -> bool:
    """pose ← q_ref; then, if τ and q̇ are finite and every |q − q_d| ≤ bound: out ← max(min(τ, peak), −peak)
    and True; else False with ``out`` untouched."""
    n = tau.shape[0]
    ok = True
    for j in range(n):
        pose[j] = q_ref[j]
        if not (math.isfinite(tau[j]) and math.isfinite(dq[j]) and abs(q[j] - q_ref[j]) <= bound):
            ok = False
    if not ok:
        return False
    for j in range(n):
        x = tau[j]
        x = x if x <= peak[j] else peak[j]  # np.minimum
        out[j] = x if x >= neg_peak[j] else neg_peak[j]  # np.maximum
    return True


class ResearchGuard(PassThroughSupervisor):
    """``PassThroughSupervisor(torque_peak, divergence_rad=divergence_rad)`` with the compiled running
    ``limit`` of the module docstring; no stop law (a research run never stops to rest)."""

    def __init__(self, torque_peak: FloatArray, divergence_rad: float) -> None:
        super().__init__(np.ascontiguousarray(torque_peak, dtype=float), divergence_rad=divergence_rad)
        self._bound = float(divergence_rad)
        self._values = self._cmd.values

    def limit(self, tau: FloatArray | None, q_ref: FloatArray | None = None) -> JointCommand:
        state = self._state
        if (tau is not None and q_ref is not None and state is not None and not self._stopping
                and clamp_within(tau, state.q, state.dq, q_ref, self._pose, self.torque_peak, self._neg_peak,
                                 self._bound, self._values)):
            return self._cmd
        return super().limit(tau, q_ref)
