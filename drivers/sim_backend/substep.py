"""The plant's per-sub-step arithmetic around Pinocchio's ABA, compiled with numba.

One job: the friction torque and the semi-implicit Euler update of ``Plant.step`` (the model is in
``plant.py``), with the friction explicit (``euler_friction``) or linearly implicit
(``implicit_friction_euler``). Pinocchio cannot be called from numba, so a free sub-step is ``pin.aba`` in
Python followed by one call of ``euler_friction``; the two replace about ten numpy ufunc calls on (n,) arrays
(about 0.3 µs each, whatever the size) per sub-step.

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


@njit(void(_V, _V, float64[:, :], _V, _V, float64, _V, _V, _V, float64, _V, _V, float64[:, ::1]), cache=True,
      nogil=True)
def implicit_friction_euler(q: FloatArray, dq: FloatArray, mass: FloatArray, nle: FloatArray, tau: FloatArray,
                            h: float, tau_motor: FloatArray, viscous: FloatArray, coulomb: FloatArray, inv_vc: float,
                            out: FloatArray, ddq: FloatArray, work: FloatArray) -> None:
    """One step of h with the friction linearly implicit, in place: solve (M + h D) Δ = h (τ − h(q, q̇)) for
    the velocity change Δ, with D = ∂τ_friction/∂q̇ = b + τ_c (1 − tanh²(q̇ / v_c)) / v_c at the old q̇ and
    ``tau`` the net torque with friction at the old q̇ (as for ABA), then q̇ ← q̇ + Δ, q ← q + h q̇, ``ddq`` ←
    Δ / h and ``friction`` at the new q̇ into ``out``. Only the upper triangle of ``mass`` is read. M + h D
    is symmetric positive definite: Cholesky, no pivoting, in ``work`` (n, n + 1; the last column is Δ)."""
    n = q.shape[0]
    a = work
    for i in range(n):
        th = math.tanh(dq[i] * inv_vc)
        for j in range(i, n):
            a[j, i] = mass[i, j]  # the lower triangle of M, from its upper one
        a[i, i] += h * (viscous[i] + coulomb[i] * inv_vc * (1.0 - th * th))
        a[i, n] = h * (tau[i] - nle[i])
    for j in range(n):  # Cholesky A = L Lᵀ in the lower triangle of a
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        a[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / a[j, j]
    for i in range(n):  # L y = x
        s = a[i, n]
        for k in range(i):
            s -= a[i, k] * a[k, n]
        a[i, n] = s / a[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ Δ = y
        s = a[i, n]
        for k in range(i + 1, n):
            s -= a[k, i] * a[k, n]
        a[i, n] = s / a[i, i]
    for j in range(n):
        ddq[j] = a[j, n] / h
        dq[j] = dq[j] + a[j, n]
        q[j] = q[j] + h * dq[j]
    friction(tau_motor, dq, viscous, coulomb, inv_vc, out)
