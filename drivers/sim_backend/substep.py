"""The plant's per-sub-step arithmetic around Pinocchio's ABA, compiled with numba.

One job: the friction torque and the semi-implicit Euler update of ``Plant.step`` (the model is in
``plant.py``). Pinocchio cannot be called from numba, so a free sub-step is ``pin.aba`` in Python followed
by one call of ``euler_friction``; the two replace about ten numpy ufunc calls on (n,) arrays (about 0.3 µs
each, whatever the size) per sub-step.

- Explicit signatures: each kernel is compiled (or loaded from numba's on-disk cache in ``__pycache__``,
  ``cache=True``) when this module is imported, never inside the loop; an argument of another type or a
  non-contiguous array raises ``TypeError`` instead of compiling a second version.
- The same IEEE double operations in the same order as the numpy expressions they replace
  (``tau_motor - viscous * dq - coulomb * tanh(dq * inv_vc)``; ``dq + h * ddq``; ``q + h * dq``), without
  fast-math, so no fused multiply-add and no reassociation. ``tanh`` is the C library's, which may differ
  from numpy's vectorised ``np.tanh`` in the last bit; either is deterministic.
- Real-time safe: no allocation, no Python objects, no exceptions; results are written in place.

Units: torques [N·m], q [rad], q̇ [rad/s], q̈ [rad/s²], h [s], ``inv_vc`` = 1 / v_c [s/rad].
"""

from __future__ import annotations

import math

from numba import float64, njit, void

from hal.types import FloatArray

_V = float64[::1]


@njit(void(_V, _V, _V, _V, float64, _V), cache=True, nogil=True)
def friction(tau_motor: FloatArray, dq: FloatArray, viscous: FloatArray, coulomb: FloatArray, inv_vc: float,
             out: FloatArray) -> None:
    """out ← τ_motor − b ⊙ q̇ − τ_c ⊙ tanh(q̇ / v_c): the motor torque less viscous and smoothed Coulomb
    friction [N·m]."""
    for j in range(out.shape[0]):
        out[j] = tau_motor[j] - viscous[j] * dq[j] - coulomb[j] * math.tanh(dq[j] * inv_vc)


@njit(void(_V, _V, _V, float64, _V, _V, _V, float64, _V), cache=True, nogil=True)
def euler_friction(q: FloatArray, dq: FloatArray, ddq: FloatArray, h: float, tau_motor: FloatArray,
                   viscous: FloatArray, coulomb: FloatArray, inv_vc: float, out: FloatArray) -> None:
    """One semi-implicit Euler step of h in place (q̇ ← q̇ + h q̈, then q ← q + h q̇), then ``friction`` at the
    new q̇ into ``out``: the torque of the next sub-step."""
    for j in range(q.shape[0]):
        dq[j] = dq[j] + h * ddq[j]
        q[j] = q[j] + h * dq[j]
    friction(tau_motor, dq, viscous, coulomb, inv_vc, out)
