"""Compiled per-cycle arithmetic of the sliding-mode family, its acceleration observer and the ELM.

The laws are documented where they are configured (``sliding_mode``, ``accel``, ``elm``); this
module holds only their arithmetic on (n,) vectors, compiled by numba in nopython mode. Every kernel has an
explicit signature, so it is compiled (or loaded from numba's cache in ``__pycache__``) at import: nothing
compiles inside the control loop. Same arithmetic as the numpy formulation, element by element and in the
same order, IEEE double without fast-math; NaN passes through a clamp (the safety limiter refuses it).
Real-time safe: no Python objects, no locks, no allocation: the kernels the control laws call per cycle write
into the caller's arrays and return nothing (numba boxing a returned array into a numpy one costs an
allocation and the unpickling of the array's type on every call); ``reach``, for analysis, returns a new array.
Why compiled, and how ``dynamic_law``'s steps stay one compiled function: ``docs/controllers.md``.

Parameter rows (``par``, shape (PARAMS, n), one row per per-joint constant of a ``SlidingMode``): the row
indices below. Observer state rows (``obs``, shape (OBSERVER_ROWS, n)): ``LAST_DQ`` (the velocity the next
difference starts from), ``RESIDUAL`` (r̂), ``EXPECTED`` (m⁺, the model's q̈ at the start of the coming
period), ``VALUE`` (â, the last estimate). ``dynamic_law``'s work rows (``work``, shape (WORK_ROWS, n)): the
``W_*`` indices. Units: those of the laws (rad, rad/s, rad/s², N·m, s).
"""

from __future__ import annotations

import numpy as np
from numba import boolean, float64, njit, types
from numpy.typing import NDArray

from hal.types import FloatArray

BoolArray = NDArray[np.bool_]
#: the ELM's arguments of ``elm_step`` between its inputs and ``frozen`` (``Elm.kernel_args``): W_in, b_in,
#: Ŵ, B̂, B̂(0), K_min, K_max, H, σ cap, dead zone, the disturbance's Ŵ_d, B̂_d (arrays), η/2·dt, e^(−λ dt),
#: Γ·dt and e^(−λ_d dt) (scalars)
ElmArgs = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
                FloatArray, FloatArray, FloatArray, FloatArray, float, float, float, float]

# ---- parameter rows of par ------------------------------------------------------------------------------
(ALPHA1, ALPHA2, ALPHA2_GAMMA, K1, K2, LOG_K3, SIGMA_CAP, VISCOUS, COULOMB, INV_VC, COULOMB_VC, RATE, TORQUE,
 REACH_POLE, REACH_BUDGET) = range(15)
PARAMS = 15
# ---- observer state rows of obs -------------------------------------------------------------------------
LAST_DQ, RESIDUAL, EXPECTED, VALUE = range(4)
OBSERVER_ROWS = 4
# ---- rows of dynamic_law's output -----------------------------------------------------------------------
OUT_S, OUT_SIGMA, OUT_U_DOT, OUT_U, OUT_K1, OUT_K2, OUT_D_HAT = range(7)
OUT_ROWS = 7
# ---- rows of dynamic_law's work array: â, e, ė, ë, ṡ, |s|^(γ−1), the jerk demand v -------------------------
W_ACC, W_E, W_DE, W_DDE, W_DS, W_S_POW, W_V = range(7)
WORK_ROWS = 7
#: floor of |s| in |s|^(γ−1) when γ < 1
S_FLOOR = 1e-4
#: the share of the reaching budget ρ_j the ELM's learned disturbance Δ̂ may take (``jerk_demand``): the
#: reaching term keeps at least 1 − LEARNED_SHARE of ρ_j whatever Δ̂ is (docs/controllers.md)
LEARNED_SHARE = 0.5

_V = float64[:]  # any layout: pinocchio's matrices are views, ours are C arrays
_M = float64[:, :]
_T = float64[:, :, :]
_B = boolean[:]


@njit(float64(float64, float64, float64), cache=True, nogil=True, error_model="numpy")
def boundary_layer(k1: float, k2: float, pole: float) -> float:
    """The width φ of the boundary layer in which K₁ sat(x/φ) + K₂ √max(|x|, φ) sat(x/φ) has slope ``pole``
    at x = 0: (K₁ + K₂√φ)/φ = pole, i.e. 1/√φ = (√(K₂² + 4K₁·pole) − K₂)/(2K₁). 0 (the sign law) for
    pole ≤ 0; inf when K₁ = K₂ = 0 (no switching part)."""
    if not pole > 0.0:
        return 0.0
    if k1 > 0.0:
        x = (np.sqrt(k2 * k2 + 4.0 * k1 * pole) - k2) / (2.0 * k1)
    elif k2 > 0.0:
        x = pole / k2
    else:
        return np.inf
    return 1.0 / (x * x)


@njit(float64(float64, float64, float64, float64, float64, float64, boolean), cache=True, nogil=True,
      error_model="numpy")
def reach_one(x: float, k1: float, k2: float, log_k3: float, cap: float, pole: float, exponential: bool) -> float:
    """One joint's reaching term: K₁ sign x + K₂|x|^½ sign x [+ (K₃^min(|x|, cap) − 1) sign x] for
    ``pole`` ≤ 0; else the switching part inside a boundary layer of slope ``pole`` at 0 (``boundary_layer``):
    (K₁ + K₂√max(|x|, φ)) sat(x/φ) [+ (K₃^min(|x|, cap) − 1) sign x]."""
    a = abs(x)
    phi = boundary_layer(k1, k2, pole)
    if phi == 0.0:
        mag = k1 + k2 * np.sqrt(a)
        if exponential:
            mag += np.expm1(log_k3 * min(a, cap))
        return np.sign(x) * mag
    out = 0.0
    if phi < np.inf:
        out = (k1 + k2 * np.sqrt(max(a, phi))) * (x / phi if a < phi else np.sign(x))
    if exponential:
        out += np.sign(x) * np.expm1(log_k3 * min(a, cap))
    return out


@njit(_V(_V, _V, _V, _M, boolean), cache=True, nogil=True, error_model="numpy")
def reach(x: FloatArray, k1: FloatArray, k2: FloatArray, par: FloatArray, exponential: bool) -> FloatArray:
    """The reaching term of every joint (``reach_one``) as a new array."""
    out = np.empty(x.shape[0])
    for j in range(x.shape[0]):
        out[j] = reach_one(x[j], k1[j], k2[j], par[LOG_K3, j], par[SIGMA_CAP, j], par[REACH_POLE, j], exponential)
    return out


@njit(float64(float64, float64), cache=True, nogil=True, error_model="numpy")
def clamp(x: float, bound: float) -> float:
    """x limited to ±bound; NaN passes through (as numpy's minimum/maximum)."""
    if x > bound:
        return bound
    if x < -bound:
        return -bound
    return x


@njit(float64(float64, _M, types.intp), cache=True, nogil=True, error_model="numpy")
def nominal_friction(dq: float, par: FloatArray, j: int) -> float:
    """Joint j's nominal friction b q̇ + τ_c tanh(q̇/v_c) [N·m] (zero without friction compensation)."""
    return par[VISCOUS, j] * dq + par[COULOMB, j] * np.tanh(dq * par[INV_VC, j])


@njit(types.void(_V, _V, _M, _V), cache=True, nogil=True, error_model="numpy")
def friction_compensated(u: FloatArray, dq: FloatArray, par: FloatArray, out: FloatArray) -> None:
    """out ← u − f(q̇), with the nominal friction f = b q̇ + τ_c tanh(q̇/v_c) [N·m]: the torque that reaches the
    rigid body under command u."""
    for j in range(u.shape[0]):
        out[j] = u[j] - nominal_friction(dq[j], par, j)


@njit(types.void(_V, _V, _V, _V, _V, _M, boolean, _V, _V), cache=True, nogil=True, error_model="numpy")
def static_acceleration(
    q: FloatArray, dq: FloatArray, q_d: FloatArray, dq_d: FloatArray, ddq_d: FloatArray, par: FloatArray,
    exponential: bool, a: FloatArray, s: FloatArray,
) -> None:
    """Classical SMC: the commanded acceleration q̈_d − α₁ė − reach(s) [rad/s²] into ``a`` and
    s = ė + α₁e [rad/s] into ``s``."""
    n = q.shape[0]
    for j in range(n):
        de = dq[j] - dq_d[j]
        s[j] = de + par[ALPHA1, j] * (q[j] - q_d[j])
        r = reach_one(s[j], par[K1, j], par[K2, j], par[LOG_K3, j], par[SIGMA_CAP, j], par[REACH_POLE, j],
                      exponential)
        a[j] = ddq_d[j] - par[ALPHA1, j] * de - r


@njit(types.void(_V, _V, _M, _V), cache=True, nogil=True, error_model="numpy")
def static_torque(rnea: FloatArray, dq: FloatArray, par: FloatArray, out: FloatArray) -> None:
    """Classical SMC: out ← the rigid-body torque plus friction compensation, within ±peak torque [N·m]."""
    for j in range(rnea.shape[0]):
        out[j] = clamp(rnea[j] + nominal_friction(dq[j], par, j), par[TORQUE, j])


@njit(types.void(_V, float64, _V, _M, float64, _V), cache=True, nogil=True, error_model="numpy")
def observe(dq: FloatArray, dt: float, model_now: FloatArray, obs: FloatArray, beta: float, out: FloatArray) -> None:
    """One step of the acceleration observer (``accel``): â = m + r̂, with
    r̂ ← r̂ + β (Δq̇/Δt − ½(m⁺ + m) − r̂). Updates ``obs`` in place; â into ``out``. A non-positive ``dt`` (no
    new measurement) leaves the state alone and gives the last â."""
    n = dq.shape[0]
    if not dt > 0.0:
        out[:] = obs[VALUE]
        return
    for j in range(n):
        raw = (dq[j] - obs[LAST_DQ, j]) / dt
        mean = 0.5 * (obs[EXPECTED, j] + model_now[j])
        r = obs[RESIDUAL, j]
        r = r + beta * (raw - mean - r)
        obs[RESIDUAL, j] = r
        obs[LAST_DQ, j] = dq[j]
        out[j] = model_now[j] + r
        obs[VALUE, j] = out[j]


@njit(types.void(_V, float64, _M, _V, types.intp, float64, float64, float64, boolean, _M), cache=True, nogil=True,
      error_model="numpy", inline="always")
def disturbance_step(features: FloatArray, bias: float, w_d: FloatArray, b_d: FloatArray, j: int, sigma: float,
                     rate_d: float, keep_d: float, hold: bool, out: FloatArray) -> None:
    """Joint j's learned disturbance Δ̂_j = Ŵ_dᵀφ + B̂_d φ₀ into ``out[2, j]``, with the unit feature vector
    (φ, φ₀) = (``features``, ``bias``), then its gradient step Ŵ_d += Γ·dt·φ σ_j, B̂_d += Γ·dt·φ₀ σ_j (σ capped;
    none while ``hold``) and the exact leakage × ``keep_d``."""
    acc = b_d[j] * bias
    for i in range(features.shape[0]):
        acc += features[i] * w_d[i, j]
    out[2, j] = acc
    if not hold:
        step = rate_d * sigma
        for i in range(features.shape[0]):
            w_d[i, j] += features[i] * step
        b_d[j] += bias * step
    if keep_d < 1.0:
        for i in range(features.shape[0]):
            w_d[i, j] *= keep_d
        b_d[j] *= keep_d


@njit(float64(_V, _V, _V, _V, _V, _M, _V, _M), cache=True, nogil=True, error_model="numpy", inline="always")
def hidden_layers(q: FloatArray, dq: FloatArray, e: FloatArray, de: FloatArray, sigma: FloatArray,
                  w_in: FloatArray, b_in: FloatArray, hidden: FloatArray) -> float:
    """The ELM's hidden layers into ``hidden`` (2, neurons): row 0 H = ReLU(W_in z + b_in) over all 5n inputs,
    row 1 the disturbance's features φ = H_d/|(H_d, 1)|, H_d the same units over (q, q̇) alone; returns the
    bias feature φ₀ = 1/|(H_d, 1)|, so that |(φ, φ₀)| = 1."""
    n = q.shape[0]
    energy = 1.0  # |(H_d, 1)|²
    for i in range(b_in.shape[0]):
        acc = 0.0
        for j in range(n):
            acc += w_in[i, j] * q[j]
        for j in range(n):
            acc += w_in[i, n + j] * dq[j]
        x = acc + b_in[i]
        hidden[1, i] = x if x > 0.0 else 0.0
        energy += hidden[1, i] * hidden[1, i]
        for j in range(n):
            acc += w_in[i, 2 * n + j] * e[j]
        for j in range(n):
            acc += w_in[i, 3 * n + j] * de[j]
        for j in range(n):
            acc += w_in[i, 4 * n + j] * sigma[j]
        x = acc + b_in[i]
        hidden[0, i] = x if x > 0.0 else 0.0
    bias = 1.0 / np.sqrt(energy)
    for i in range(b_in.shape[0]):
        hidden[1, i] *= bias
    return bias


@njit(
    types.void(_V, _V, _V, _V, _V, _M, _V, _T, _M, _M, _M, _M, _M, _V, _V, _M, _V, float64, float64, float64,
               float64, _B, _B, _M),
    cache=True, nogil=True, error_model="numpy",
)
def elm_step(
    q: FloatArray, dq: FloatArray, e: FloatArray, de: FloatArray, sigma: FloatArray,
    w_in: FloatArray, b_in: FloatArray, w: FloatArray, b: FloatArray, b0: FloatArray, kmin: FloatArray,
    kmax: FloatArray, hidden: FloatArray, cap: FloatArray, dead: FloatArray, w_d: FloatArray, b_d: FloatArray,
    rate: float, keep: float, rate_d: float, keep_d: float, frozen: BoolArray, clamped: BoolArray,
    out: FloatArray,
) -> None:
    """The ELM's outputs for this step, then one adaptation step (``elm``).

    ``w_in`` (neurons, 5n) already scaled by the inputs' normalisation; ``w`` (2, neurons, n) and ``b``
    (2, n) are the gains' output weights Ŵ, B̂, ``w_d`` (neurons, n) and ``b_d`` (n,) the disturbance's Ŵ_d,
    B̂_d, all updated in place; ``hidden`` (2, neurons) receives H over all inputs and the disturbance's
    features φ, H_d over (q, q̇) alone with (H_d, 1) scaled to unit length (its bias feature φ₀ = 1/|(H_d, 1)|);
    ``rate`` is η/2 · dt, ``keep`` = e^(−λ dt) (1: no leakage), ``rate_d`` = Γ·dt (0: Δ̂ does not grow) and
    ``keep_d`` = e^(−λ_d dt). ``out`` (3, n) receives K̂₁, K̂₂ (clipped into [kmin, kmax]) and
    Δ̂ = Ŵ_dᵀφ + B̂_dφ₀, before the step. Δ̂ does not grow on a ``frozen`` joint nor on a ``clamped`` one
    (its reaching term or Δ̂ itself was on its bound in the last step, ``jerk_demand``).
    """
    n = q.shape[0]
    neurons = b_in.shape[0]
    bias = hidden_layers(q, dq, e, de, sigma, w_in, b_in, hidden)
    for j in range(n):
        a = min(abs(sigma[j]), cap[j])
        growth_0 = a
        growth_1 = a * np.sqrt(a)
        for k in range(2):
            acc = 0.0
            for i in range(neurons):
                acc += hidden[0, i] * w[k, i, j]
            raw = acc + b[k, j]
            g = raw
            if g < kmin[k, j]:
                g = kmin[k, j]
            if g > kmax[k, j]:
                g = kmax[k, j]
            out[k, j] = g
            # dead zone, projection and a saturated actuator stop the growth
            if a >= dead[j] and raw < kmax[k, j] and not frozen[j]:
                step = rate * (growth_0 if k == 0 else growth_1)
                for i in range(neurons):
                    w[k, i, j] += hidden[0, i] * step
                b[k, j] += step
            if keep < 1.0:  # the exact leakage decay over dt
                for i in range(neurons):
                    w[k, i, j] *= keep
                b[k, j] -= (1.0 - keep) * (b[k, j] - b0[k, j])
        disturbance_step(hidden[1], bias, w_d, b_d, j, min(max(sigma[j], -cap[j]), cap[j]), rate_d, keep_d,
                         rate_d == 0.0 or frozen[j] or clamped[j], out)


@njit(types.void(_V, _V, _V, _V, _V, _V, _M, float64, _M, _V, _V, _V, _V, _V), cache=True, nogil=True,
      error_model="numpy", inline="always")
def surfaces(
    q: FloatArray, dq: FloatArray, q_d: FloatArray, dq_d: FloatArray, ddq_d: FloatArray, acc: FloatArray,
    par: FloatArray, gamma: float, out: FloatArray, e: FloatArray, de: FloatArray, dde: FloatArray, ds: FloatArray,
    s_pow: FloatArray,
) -> None:
    """The dynamic law's errors and surfaces at the estimated acceleration ``acc``: e, ė, ë, ṡ and |s|^(γ−1)
    into the given (n,) arrays, s and σ into rows ``OUT_S`` and ``OUT_SIGMA`` of ``out``."""
    for j in range(q.shape[0]):
        e[j] = q[j] - q_d[j]
        de[j] = dq[j] - dq_d[j]
        s = de[j] + par[ALPHA1, j] * e[j]
        dde[j] = acc[j] - ddq_d[j]
        ds[j] = dde[j] + par[ALPHA1, j] * de[j]
        abs_s = abs(s)
        s_pow[j] = (abs_s if gamma >= 1.0 else max(abs_s, S_FLOOR)) ** (gamma - 1.0)  # |s|^(γ−1)
        out[OUT_S, j] = s
        out[OUT_SIGMA, j] = ds[j] + par[ALPHA2, j] * s * s_pow[j]  # sign(s)|s|^γ = s |s|^(γ−1)


@njit(types.void(_V, _V, _V, _M, _M, _M, _V, _V, _V, _M, _M, boolean, _B, _V), cache=True, nogil=True,
      error_model="numpy", inline="always")
def jerk_demand(
    dq: FloatArray, acc: FloatArray, dddq_d: FloatArray, ddq_dq: FloatArray, ddq_dv: FloatArray, M: FloatArray,
    dde: FloatArray, ds: FloatArray, s_pow: FloatArray, out: FloatArray, par: FloatArray, exponential: bool,
    clamped: BoolArray, v: FloatArray,
) -> None:
    """The joint jerk the law asks for, q⃛_d − (Ḟ + Ġu) − α₁ë − α₂γ|s|^(γ−1) ṡ − (reach(σ) + Δ̂), into ``v``;
    σ, the gains K̂₁, K̂₂ and the learned disturbance Δ̂ come from ``out``'s rows. With ρ_j = REACH_BUDGET/M_jj,
    the jerk with which the joint's own inertia takes its share of the torque-rate limit, Δ̂_j is limited to
    ±LEARNED_SHARE·ρ_j (written back to its row) and reach(σ) + Δ̂ to ±ρ_j; ``clamped`` (n,) receives which
    joints either limit held."""
    n = dq.shape[0]
    for j in range(n):
        f_q = 0.0
        f_v = 0.0
        for k in range(n):
            f_q += ddq_dq[j, k] * dq[k]
            f_v += ddq_dv[j, k] * acc[k]
        bound = par[REACH_BUDGET, j] / M[j, j]
        learned = out[OUT_D_HAT, j]
        out[OUT_D_HAT, j] = d_hat = clamp(learned, LEARNED_SHARE * bound)
        r = reach_one(out[OUT_SIGMA, j], out[OUT_K1, j], out[OUT_K2, j], par[LOG_K3, j], par[SIGMA_CAP, j],
                      par[REACH_POLE, j], exponential) + d_hat
        clamped[j] = abs(r) >= bound or abs(learned) >= LEARNED_SHARE * bound
        r = clamp(r, bound)
        v[j] = dddq_d[j] - f_q - f_v - par[ALPHA1, j] * dde[j] - (par[ALPHA2_GAMMA, j] * s_pow[j]) * ds[j] - r


@njit(types.void(_V, _M, _M, _V, _V, _V, float64, _M, _M, _M, _B, _V), cache=True, nogil=True,
      error_model="numpy", inline="always")
def integrate(
    v: FloatArray, M: FloatArray, Minv: FloatArray, dq: FloatArray, u: FloatArray, m_now: FloatArray, h: float,
    par: FloatArray, out: FloatArray, obs: FloatArray, saturated: BoolArray, friction: FloatArray,
) -> None:
    """u = w + f(q̇): the sliding part w = u − f(q̇_prev) advances by h·ẇ, ẇ = M v, and the nominal friction f
    is added at the measured q̇, not integrated (its derivative through the steep Coulomb slope would close a
    sampled loop of gain h·τ_c/(v_c·M_jj), over 1 on the light joints). The command's rate u̇ = ẇ + Δf/h is
    clipped to the rate limit and u + h·u̇ to the peak torque: rows ``OUT_U_DOT`` and ``OUT_U`` of ``out``.
    ``friction`` (n,) holds f of the last command and is updated.
    Then the observer's m⁺ = m + M⁻¹(u_new − u) and which joints saturated."""
    n = dq.shape[0]
    for j in range(n):
        m_v = 0.0
        for k in range(n):
            m_v += M[j, k] * v[k]
        f_now = nominal_friction(dq[j], par, j)
        rate = m_v + (f_now - friction[j]) / h if h > 0.0 else m_v
        rate = clamp(rate, par[RATE, j])
        out[OUT_U_DOT, j] = rate
        out[OUT_U, j] = clamp(u[j] + h * rate, par[TORQUE, j])
        friction[j] = f_now
    for j in range(n):
        du = 0.0
        for k in range(n):
            du += Minv[j, k] * (out[OUT_U, k] - u[k])
        obs[EXPECTED, j] = m_now[j] + du
        saturated[j] = abs(out[OUT_U, j]) >= par[TORQUE, j]


@njit(
    types.void(_V, _V, _V, _V, _V, _V, _V, _M, _M, _M, _M, _V, _M, float64, float64, _M, float64, float64, boolean,
               boolean, _M, _V, _T, _M, _M, _M, _M, _M, _V, _V, _M, _V, float64, float64, float64, float64, _B, _B,
               _V, _M, _M),
    cache=True, nogil=True, error_model="numpy",
)
def dynamic_law(
    q: FloatArray, dq: FloatArray, q_d: FloatArray, dq_d: FloatArray, ddq_d: FloatArray, dddq_d: FloatArray,
    m_now: FloatArray, ddq_dq: FloatArray, ddq_dv: FloatArray, M: FloatArray, Minv: FloatArray,
    u: FloatArray, par: FloatArray, gamma: float, h: float,
    obs: FloatArray, dt_obs: float, beta: float, exponential: bool,
    adaptive: bool, w_in: FloatArray, b_in: FloatArray, w: FloatArray, b: FloatArray, b0: FloatArray,
    kmin: FloatArray, kmax: FloatArray, hidden: FloatArray, cap: FloatArray, dead: FloatArray, w_d: FloatArray,
    b_d: FloatArray, rate: float, keep: float, rate_d: float, keep_d: float, saturated: BoolArray,
    clamped: BoolArray, friction: FloatArray, out: FloatArray, work: FloatArray,
) -> None:
    """One step of the dynamic law (``sliding_mode``): observer, surfaces, gains, u̇ and u = ∫u̇.

    Inputs: the measured state and the reference; the nominal model at the applied torque (q̈ ``m_now``,
    ∂q̈/∂q, ∂q̈/∂q̇, M and M⁻¹); the integrator's u [N·m]; ``par`` (PARAMS, n); γ; the integration step
    ``h`` [s] (0: u does not move); the observer's state ``obs``, its step ``dt_obs`` [s] (≤ 0: no new
    measurement) and gain β; and, when ``adaptive``, the ELM's arrays as ``elm_step`` takes them (ignored
    otherwise). ``saturated`` (n,) says which joints were at their torque limit, ``clamped`` (n,) which had
    their reaching term on its budget: both freeze the ELM's growth (``clamped`` only the disturbance's) and
    are then overwritten with this step's. ``friction`` (n,) is the nominal friction in the last command
    (``integrate``), updated.

    Writes ``out`` (OUT_ROWS, n), which must not share memory with ``u``: s, σ, u̇ (after the rate clamp),
    the new u, K̂₁, K̂₂ and Δ̂ (the constant gains and 0 when not adaptive). Updates ``obs`` (including m⁺) in place.
    ``work`` (WORK_ROWS, n) holds the step's intermediate vectors (the ``W_*`` rows), overwritten.
    """
    acc, e, de, dde, ds, s_pow = work[W_ACC], work[W_E], work[W_DE], work[W_DDE], work[W_DS], work[W_S_POW]
    observe(dq, dt_obs, m_now, obs, beta, acc)
    surfaces(q, dq, q_d, dq_d, ddq_d, acc, par, gamma, out, e, de, dde, ds, s_pow)
    if adaptive:
        elm_step(q, dq, e, de, out[OUT_SIGMA], w_in, b_in, w, b, b0, kmin, kmax, hidden, cap, dead, w_d, b_d, rate,
                 keep, rate_d, keep_d, saturated, clamped, out[OUT_K1: OUT_D_HAT + 1])
    else:
        out[OUT_K1] = par[K1]
        out[OUT_K2] = par[K2]
        out[OUT_D_HAT] = 0.0
    v = work[W_V]
    jerk_demand(dq, acc, dddq_d, ddq_dq, ddq_dv, M, dde, ds, s_pow, out, par, exponential, clamped, v)
    integrate(v, M, Minv, dq, u, m_now, h, par, out, obs, saturated, friction)
