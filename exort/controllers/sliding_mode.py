"""The paper's sliding-mode family, one implementation (rows ``smc``, ``dsmc``, ``dsmc_exp``,
``dtsmc_exp`` and ``adtsmc_exp`` are configurations of it, see ``configs/controllers/``).

Errors e = q − q_d, ė, ë (paper's x̃₁, x̃₂); nominal model M, h = C q̇ + g, friction f(q̇) of the robot
config; the state equation q̈ = F + G u with **G = M⁻¹** (the paper prints −M⁻¹: a typo).

Surfaces (eq. 6-7)::

    s = ė + α₁ e,    σ = ṡ + α₂ |s|^γ sign(s),   ṡ = ë + α₁ ė,   0 < γ < 2 (γ = 1: plain surface)

Reaching term, per joint (eq. 16/33; the exponential part is optional)::

    reach(x) = K₁ sign(x) + K₂ |x|^½ sign(x) + [(K₃^min(|x|, x_cap) − 1) sign(x)]

The exponent is capped at ``sigma_cap`` (paper-notes decision 2): K₃^|σ| grows without bound and
overflows under scenario 2's large initial errors; past the cap the term stays at K₃^cap − 1.

``law: static`` — classical SMC (row ``smc``): u is set directly from s::

    u = M (q̈_d − α₁ ė − reach(s)) + h(q, q̇) + f(q̇)             (one RNEA pass)

so ṡ = −reach(s) on the nominal model; u switches with sign(s) and chatters.

``law: dynamic`` — DSMC family: the law sets u̇ and u = ∫u̇ dt is continuous (eq. 14-17). With
q⃛ = Ḟ + Ġu + G u̇ and σ̇ = e⃛ + α₁ë + α₂γ|s|^{γ−1}ṡ, asking σ̇ = −reach(σ) gives::

    u̇ = M [q⃛_d − (Ḟ + Ġu) − α₁ ë − α₂ γ |s|^{γ−1} ṡ − reach(σ)] + f′(q̇) ⊙ q̈

- q̈ and ë come from the *measured* acceleration estimate (``accel.AccelerationEstimator``: the
  nominal model's q̈ at the applied torque plus the low-pass filtered measured residual), not from the
  model alone (paper-notes decision 1), so σ sees the real plant without the filter's lag in the loop.
- Ḟ + Ġu = ∂q̈/∂q · q̇ + ∂q̈/∂q̇ · q̈, the nominal model's analytic derivatives at the applied torque
  (``pinocchio.computeABADerivatives`` with τ = u − f(q̇)). The friction's own derivative appears as
  f′(q̇) ⊙ q̈ (M M⁻¹ cancels), so that ∫u̇ carries the friction compensation. For γ < 1, |s|^{γ−1} is
  evaluated at max(|s|, 10⁻⁴) to stay finite at s = 0.
- u̇ is clipped to the actuator's torque-rate limit, so |Δu| ≤ rate_limit · h per step, where h is the
  control period (the shortest positive dt since reset). A late cycle (dt > h: the loop stalled and
  skipped ahead) held the last command through the gap, so u and the ELM advance by h, not by dt; the
  acceleration observer still differences over the real dt, and only new measurements (a changed
  ``stamp_ns``: not the state ``reset`` started from, nor a repeated sample). A cycle with dt ≤ 0 (no
  time has passed) advances neither u nor the ELM. The torque the safety limiter actually let through comes
  back through ``track`` (anti-windup by tracking), so u never drifts from the torque the arm gets.
- Anti-windup (paper-notes decision 3): u is clamped to the robot's peak torque after each integration
  step, so the integrator never runs into the limit; a joint at its limit leaves it as soon as u̇
  reverses. The ELM does not adapt on a saturated joint.
- u starts (``reset``) at the static equivalent torque M(q̈_d − α₁ė) + h + f, the torque the nominal
  model says the arm needs, rather than at 0 (which would drop the arm while ∫u̇ builds up).
- Gains K₁, K₂ are constants or come from the ELM (``gains: elm``, ``elm.ElmGains``). All gains may be
  per joint; the shipped ones are one scalar times M₁₁/M_ii (see ``exort.tuning``).
- γ > 1 (the paper's 1.3) is faster than the plain surface only while |s| > 1; ṡ = −α₂|s|^γ sign(s)
  reaches s = 0 in finite time only for γ < 1. The reaching of σ is finite-time for any γ (K₁ sign σ).

``update`` is real-time safe: for the dynamic law one ``computeABADerivatives`` and one ``crba`` (about
4 µs) and a few dozen small numpy operations; no allocation beyond temporaries. ``diagnostics()``
returns the last step's ``s``, ``sigma`` and ``u_dot`` (dynamic law) and ``K1``, ``K2`` (ELM gains).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exort.config import Section
from exort.controllers.accel import AccelerationEstimator
from exort.controllers.elm import ElmConfig, ElmGains
from exort.model import RobotModel
from exort.trajectory.reference import Reference
from hal.types import FloatArray, JointState

#: floor of |s| in |s|^(γ−1) when γ < 1
S_FLOOR = 1e-4


class SlidingMode:
    """One sliding-mode controller of the family (see the module docstring).

    Args:
        robot: the nominal model.
        name: the controller's config name.
        dynamic: True: the law sets u̇ (DSMC family); False: u directly (classical SMC).
        alpha1, alpha2: surface slopes [1/s], per joint (alpha2 unused by the static law).
        gamma: terminal exponent, 0 < γ < 2.
        k1, k2: reaching gains (rad/s² for the static law, rad/s³ for the dynamic law), per joint.
        k3: base of the exponential term (> 1), per joint, or None for no exponential term.
        sigma_cap: cap of |x| in the exponent of the exponential term.
        elm: ELM configuration for adaptive K₁, K₂, or None for constant gains.
        accel_cutoff_hz: corner frequency of the acceleration estimate [Hz].
        friction_compensation: include the robot config's friction model in the law.
        rate_limit: |u̇| bound [N·m/s] per joint (default: the robot's torque-rate limit).
    """

    def __init__(
        self,
        robot: RobotModel,
        name: str,
        *,
        dynamic: bool,
        alpha1: FloatArray,
        alpha2: FloatArray,
        gamma: float,
        k1: FloatArray,
        k2: FloatArray,
        k3: FloatArray | None,
        sigma_cap: float,
        elm: ElmConfig | None = None,
        accel_cutoff_hz: float = 40.0,
        friction_compensation: bool = True,
        rate_limit: FloatArray | None = None,
    ) -> None:
        if not 0.0 < gamma < 2.0:
            raise ValueError(f"gamma must be in (0, 2), got {gamma}")
        if k3 is not None and not np.all(np.asarray(k3) > 1.0):
            raise ValueError(f"k3 must be > 1, got {k3}")
        n = robot.n
        self.name = name
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.n = n
        self.dynamic = dynamic
        self.alpha1 = np.broadcast_to(np.asarray(alpha1, dtype=float), (n,)).copy()
        self.alpha2 = np.broadcast_to(np.asarray(alpha2, dtype=float), (n,)).copy()
        self.gamma = float(gamma)
        self.k1 = np.broadcast_to(np.asarray(k1, dtype=float), (n,)).copy()
        self.k2 = np.broadcast_to(np.asarray(k2, dtype=float), (n,)).copy()
        self.k3 = None if k3 is None else np.broadcast_to(np.asarray(k3, dtype=float), (n,)).copy()
        self.sigma_cap = float(sigma_cap)
        self._log_k3 = np.log(self.k3) if self.k3 is not None else np.zeros(n)
        self.friction_compensation = friction_compensation
        self.torque_limit = np.asarray(robot.torque_peak, dtype=float)
        self.rate_limit = np.asarray(robot.torque_rate_limit if rate_limit is None else rate_limit, dtype=float)
        self._neg_torque_limit = -self.torque_limit
        self._neg_rate_limit = -self.rate_limit
        self.accel = AccelerationEstimator(n, accel_cutoff_hz)
        self.elm = ElmGains(elm, n, self.k1, self.k2) if elm is not None else None
        # the coefficient α₂γ of |s|^(γ−1) ṡ, and the friction model's parameters (f′ = visc + coul/v_c sech²)
        self._a2g = self.alpha2 * self.gamma
        self._visc = robot.viscous_friction * (1.0 if friction_compensation else 0.0)
        self._coul = robot.coulomb_friction * (1.0 if friction_compensation else 0.0)
        self._inv_vc = 1.0 / robot.coulomb_velocity
        self._coul_vc = self._coul * self._inv_vc
        self._gm1 = self.gamma - 1.0
        # scalars of the cycle as (n,) vectors (an array-array ufunc is ~40 % cheaper than array-scalar on
        # 5 elements; the elementwise results are the same bit for bit); _h_vec follows the control period
        self._inv_vc_vec = np.full(n, self._inv_vc)
        self._cap_vec = np.full(n, self.sigma_cap)
        self._ones = np.ones(n)
        self._h_vec = np.zeros(n)
        self._zeros = np.zeros(n)  # the step of a cycle with dt <= 0 (read only)
        self.u = np.zeros(n)
        self._period = np.inf  # the shortest positive dt since reset: the control period [s]
        self._m_now = self._u_prev = self.u  # the last update's model q̈ and the u it started from (track)
        self._saturated = np.zeros(n, dtype=bool)
        self._stamp = -1  # stamp_ns of the last measurement the acceleration estimator took
        self._diag: dict[str, FloatArray] = {}

    # ---- the reaching term ------------------------------------------------------------------------
    def reach(self, x: FloatArray, k1: FloatArray, k2: FloatArray) -> FloatArray:
        """K₁ sign(x) + K₂|x|^½ sign(x) [+ (K₃^min(|x|, cap) − 1) sign(x)], per joint."""
        a = np.abs(x)
        mag = k1 + k2 * np.sqrt(a)
        if self.k3 is not None:
            mag += np.expm1(self._log_k3 * np.minimum(a, self._cap_vec))
        return np.sign(x) * mag

    def _friction(self, dq: FloatArray) -> FloatArray:
        """Nominal friction torque f(q̇) [N·m] (zero without friction compensation)."""
        return np.asarray(self._visc * dq + self._coul * np.tanh(dq * self._inv_vc))

    # ---- protocol ---------------------------------------------------------------------------------
    def reset(self, state: JointState, ref: Reference) -> None:
        """Clear the integrator, filter and adaptive weights; u starts at the static equivalent torque."""
        de = state.dq - ref.dq
        a0 = ref.ddq - self.alpha1 * de
        tau = pin.rnea(self.model, self.data, state.q, state.dq, a0) + self._friction(state.dq)
        self.u = np.clip(tau, -self.torque_limit, self.torque_limit)
        self._saturated = np.abs(self.u) >= self.torque_limit
        self._period = np.inf
        self.accel.reset(state.dq, a0)  # the model's q̈ under u0 (exact unless u0 was clipped)
        self._stamp = state.stamp_ns  # the measurement the estimator has differenced up to
        if self.elm is not None:
            self.elm.reset()
        s = de + self.alpha1 * (state.q - ref.q)
        self._diag = {"s": s}
        if self.dynamic:
            self._diag.update(sigma=np.zeros(self.n), u_dot=np.zeros(self.n))
            if self.elm is not None:
                self._diag.update(K1=self.elm.gains[0], K2=self.elm.gains[1])

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        """One control step; returns the torque command [N·m] (within ±peak torque)."""
        q = state.q
        dq = state.dq
        e = q - ref.q
        de = dq - ref.dq
        s = de + self.alpha1 * e
        if not self.dynamic:
            a = ref.ddq - self.alpha1 * de - self.reach(s, self.k1, self.k2)
            tau = pin.rnea(self.model, self.data, q, dq, a) + self._friction(dq)
            self.u = np.minimum(np.maximum(tau, self._neg_torque_limit), self.torque_limit)
            self._diag = {"s": s}
            return self.u

        # after a late cycle (dt longer than the shortest positive period since reset, i.e. the control
        # period) the command was held through the gap: u and the ELM advance by one period, not by the gap
        # (see track); a cycle in which no time has passed (dt <= 0) advances them by nothing
        if 0.0 < dt < self._period:
            self._period = dt
            self._h_vec.fill(dt)
        h, hv = (self._period, self._h_vec) if dt > 0.0 else (0.0, self._zeros)
        th = np.tanh(dq * self._inv_vc_vec)
        data = self.data
        pin.computeABADerivatives(self.model, data, q, dq, self.u - (self._visc * dq + self._coul * th))
        m_now = data.ddq  # the nominal model's q̈ at the applied torque
        # a measurement the estimator has already seen (the one reset started from, a repeated sample) is no
        # new velocity: differencing it over dt would read Δq̇ = 0 as a deceleration
        fresh = state.stamp_ns != self._stamp
        self._stamp = state.stamp_ns
        acc = self.accel.update(dq, dt if fresh else 0.0, m_now)
        dde = acc - ref.ddq
        ds = dde + self.alpha1 * de
        abs_s = np.abs(s)
        s_pow1 = (abs_s if self.gamma >= 1.0 else np.maximum(abs_s, S_FLOOR)) ** self._gm1  # |s|^(γ−1)
        sigma = ds + self.alpha2 * s * s_pow1  # sign(s)|s|^γ = s |s|^(γ−1)
        if self.elm is None:
            k1, k2 = self.k1, self.k2
        else:
            gains = self.elm.update(q, dq, e, de, sigma, h, self._saturated)
            k1, k2 = gains[0], gains[1]
        # (matrix.dot(vector) is matmul's BLAS product without its dispatch: same bits, half the cost)
        v = (ref.dddq - data.ddq_dq.dot(dq) - data.ddq_dv.dot(acc)  # q⃛_d − (Ḟ + Ġu)
             - self.alpha1 * dde - (self._a2g * s_pow1) * ds - self.reach(sigma, k1, k2))
        u_dot = pin.crba(self.model, data, q).dot(v) + (self._visc + self._coul_vc * (self._ones - th * th)) * acc
        u_dot = np.minimum(np.maximum(u_dot, self._neg_rate_limit), self.rate_limit)
        u = np.minimum(np.maximum(self.u + hv * u_dot, self._neg_torque_limit), self.torque_limit)
        self._m_now, self._u_prev = m_now, self.u
        self.accel.expect(m_now + data.Minv.dot(u - self.u))
        self._saturated = np.abs(u) >= self.torque_limit
        self.u = u
        self._diag = {"s": s, "sigma": sigma, "u_dot": u_dot}
        if self.elm is not None:
            self._diag["K1"] = k1
            self._diag["K2"] = k2
        return u

    def track(self, applied: FloatArray) -> None:
        """Anti-windup by tracking: the torque actually written [N·m] becomes the integrator's state.

        The safety limiter clamps torque and torque rate *per written command* after the law; after a late
        cycle (a multi-period ``dt``) ∫u̇ can ask for more than one command may change. Carrying on from
        its own u would leave the law integrating, and predicting q̈ (the observer's ``expect``) from, a
        torque the arm never got, which runs away. So a limited joint continues from the written torque,
        counts as saturated (the ELM does not adapt on it), and the observer expects the model's q̈ at
        the written torque. Real-time safe: a comparison, and on a limited cycle one 5×5 product.
        """
        if not self.dynamic or applied.tolist() == self.u.tolist():  # = np.array_equal, 6× cheaper on (n,)
            return
        limited = applied != self.u
        self.accel.expect(self._m_now + self.data.Minv.dot(applied - self._u_prev))
        self._saturated |= limited
        self.u = np.array(applied, dtype=float)

    def diagnostics(self) -> dict[str, FloatArray]:
        """The last step's surfaces (``s``, ``sigma``), ``u_dot`` [N·m/s] and ELM gains ``K1``, ``K2``.

        The arrays are fresh each step (never overwritten later), so callers may keep them.
        """
        return self._diag

    # ---- configuration ----------------------------------------------------------------------------
    @classmethod
    def from_config(cls, robot: RobotModel, params: Section, name: str) -> SlidingMode:
        """Build from the ``params`` of a ``type: sliding_mode`` controller YAML (keys as the __init__ args;
        ``law: static|dynamic``, ``exponential: bool`` with ``k3``, ``gains: constant|elm`` with ``elm:``)."""
        n = robot.n
        dynamic = params.choice("law", ("static", "dynamic")) == "dynamic"
        alpha1 = params.vector("alpha1", n)
        alpha2 = params.vector("alpha2", n) if dynamic else np.zeros(n)
        gamma = params.number("gamma", lo=1e-6, hi=2 - 1e-6) if dynamic else 1.0
        k1 = params.vector("k1", n)
        k2 = params.vector("k2", n)
        exponential = params.take("exponential", bool, False)
        k3 = params.vector("k3", n) if exponential else None
        if k3 is not None:
            params.require("k3", k3, 1.0, strict=True, joints=robot.joint_names)
        sigma_cap = params.number("sigma_cap", 30.0, lo=1e-9) if exponential else 30.0
        elm_cfg = None
        if params.choice("gains", ("constant", "elm"), "constant") == "elm":
            if not dynamic:
                raise params.error("gains", "ELM gains need law: dynamic")
            elm_cfg = ElmConfig.from_section(params.section("elm"), n)
        accel = params.number("accel_cutoff_hz", 40.0, lo=1e-3) if dynamic else 40.0
        friction = params.take("friction_compensation", bool, True)
        rate = params.vector("rate_limit", n, None)
        params.done()
        for key, arr in (("alpha1", alpha1), ("alpha2", alpha2), ("k1", k1), ("k2", k2)):
            params.require(key, arr, 0.0, strict=key == "alpha1", joints=robot.joint_names)
        if rate is not None:
            params.require("rate_limit", rate, 0.0, strict=True, joints=robot.joint_names)
        return cls(
            robot,
            name,
            dynamic=dynamic,
            alpha1=alpha1,
            alpha2=alpha2,
            gamma=gamma,
            k1=k1,
            k2=k2,
            k3=k3,
            sigma_cap=sigma_cap,
            elm=elm_cfg,
            accel_cutoff_hz=accel,
            friction_compensation=friction,
            rate_limit=rate,
        )
