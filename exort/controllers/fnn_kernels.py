"""Compiled per-cycle arithmetic of ``asmc_fnn`` (``fnn``): the rule firing strengths, the commanded
acceleration with the FNN's estimate f̂ and its adaptation, and the torque.

The law is documented where it is configured (``fnn``); this module holds only its arithmetic on (n,)
vectors, compiled by numba in nopython mode with explicit signatures (compiled, or loaded from numba's cache,
at import: nothing compiles inside the control loop), IEEE double without fast-math, as ``kernels``.

Parameter rows (``par``, shape (FNN_PARAMS, n)) and output rows (FNN_OUT_ROWS, n): the indices below.
Units: those of the law (rad, rad/s, rad/s², N·m, s).
Real-time safe: no Python objects, no locks, no allocation; the kernels write into the caller's arrays and
return nothing.
"""

from __future__ import annotations

import numpy as np
from numba import float64, njit, types

from exort.controllers.kernels import clamp
from hal.types import FloatArray

_V = float64[:]
_M = float64[:, :]

# ---- asmc_fnn (``fnn``) ----------------------------------------------------------------------------------
# rows of the FNN controller's ``par``
FNN_ALPHA1, FNN_K_S, FNN_K_R, FNN_GAMMA_W, FNN_THETA_MAX, FNN_VISCOUS, FNN_COULOMB, FNN_VC, FNN_TORQUE = range(9)
FNN_PARAMS = 9
# rows of the FNN law's output table: a, s, f̂, e, ė (``fnn_acceleration``) and the torque (``fnn_torque``)
FNN_A, FNN_S, FNN_F_HAT, FNN_E, FNN_DE, FNN_U = range(6)
FNN_OUT_ROWS = 6
#: membership centres of the FNN (normalised units)
FNN_CENTRES = (-1.0, 0.0, 1.0)


@njit(types.void(_V, _V, float64, float64, float64, _M), cache=True, nogil=True, error_model="numpy")
def fnn_firing(e: FloatArray, de: FloatArray, inv_e: float, inv_de: float, inv_width: float,
               xi: FloatArray) -> None:
    """The normalised rule firing strengths ξ (n, 9) of the FNN into ``xi``: Gaussian memberships
    exp(−((z − c)/b)²) of z = (e/e_scale, ė/de_scale) at the centres ``FNN_CENTRES``, product rules
    (rule 3j + k pairs centre j of e with centre k of ė), divided by their sum."""
    for i in range(e.shape[0]):
        z_e = e[i] * inv_e
        z_de = de[i] * inv_de
        total = 0.0
        for j in range(3):
            x = (z_e - FNN_CENTRES[j]) * inv_width
            mu_e = np.exp(-(x * x))
            for k in range(3):
                y = (z_de - FNN_CENTRES[k]) * inv_width
                w = mu_e * np.exp(-(y * y))
                xi[i, 3 * j + k] = w
                total += w
        total += 1e-300
        for r in range(9):
            xi[i, r] /= total


@njit(types.void(_V, _V, _V, _V, _V, _M, _M, float64, float64, float64, float64, _M, _M), cache=True, nogil=True,
      error_model="numpy")
def fnn_acceleration(
    q: FloatArray, dq: FloatArray, q_d: FloatArray, dq_d: FloatArray, ddq_d: FloatArray, theta: FloatArray,
    par: FloatArray, phi: float, inv_e: float, inv_de: float, inv_width: float, xi: FloatArray, out: FloatArray,
) -> None:
    """The FNN law's commanded acceleration a = q̈_d − α₁ė − f̂ − k_s s − k_r tanh(s/φ) [rad/s²].

    Into rows of ``out`` (FNN_OUT_ROWS, n): a, s = ė + α₁e [rad/s], f̂ = θᵀξ [rad/s²], e and ė; ``xi``
    receives ξ."""
    n = q.shape[0]
    e = out[FNN_E]
    de = out[FNN_DE]
    for i in range(n):
        e[i] = q[i] - q_d[i]
        de[i] = dq[i] - dq_d[i]
    fnn_firing(e, de, inv_e, inv_de, inv_width, xi)
    for i in range(n):
        s = de[i] + par[FNN_ALPHA1, i] * e[i]
        f_hat = 0.0
        for r in range(9):
            f_hat += theta[i, r] * xi[i, r]
        out[FNN_A, i] = (ddq_d[i] - par[FNN_ALPHA1, i] * de[i] - f_hat - par[FNN_K_S, i] * s
                         - par[FNN_K_R, i] * np.tanh(s / phi))
        out[FNN_S, i] = s
        out[FNN_F_HAT, i] = f_hat


@njit(types.void(_V, _V, _V, _M, _M, _M, float64, float64, _V), cache=True, nogil=True, error_model="numpy")
def fnn_torque(rnea: FloatArray, dq: FloatArray, s: FloatArray, xi: FloatArray, theta: FloatArray,
               par: FloatArray, leakage: float, dt: float, out: FloatArray) -> None:
    """The FNN law's torque into ``out``: RNEA plus friction compensation f = b q̇ + τ_c tanh(q̇/v_c), within
    ±peak torque [N·m]; then one adaptation step of θ in place, θ ← θ + dt (Γ s ξ − λ θ), clipped to ±θ_max."""
    n = rnea.shape[0]
    for i in range(n):
        f = par[FNN_VISCOUS, i] * dq[i] + par[FNN_COULOMB, i] * np.tanh(dq[i] / par[FNN_VC, i])
        out[i] = clamp(rnea[i] + f, par[FNN_TORQUE, i])
        gs = par[FNN_GAMMA_W, i] * s[i]
        hi = par[FNN_THETA_MAX, i]
        for r in range(9):
            th = theta[i, r] + dt * (gs * xi[i, r] - leakage * theta[i, r])
            theta[i, r] = clamp(th, hi)
