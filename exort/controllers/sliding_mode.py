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
  per joint; the shipped ones are one scalar times M₁₁/M_ii (see ``exort.research.tuning``).
- γ > 1 (the paper's 1.3) is faster than the plain surface only while |s| > 1; ṡ = −α₂|s|^γ sign(s)
  reaches s = 0 in finite time only for γ < 1. The reaching of σ is finite-time for any γ (K₁ sign σ).

``update`` is real-time safe: for the dynamic law one ``computeABADerivatives`` and one ``crba`` (about
4 µs) around two compiled calls (``kernels.friction_compensated`` and ``kernels.dynamic_law``: observer,
surfaces, ELM, u̇ and u in one), for the static law one RNEA between two; the only allocations are the
fresh output arrays. ``diagnostics()`` returns the last step's ``s``, ``sigma`` and ``u_dot`` (dynamic
law) and ``K1``, ``K2`` (ELM gains), views of that step's fresh output.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exort.controllers import kernels
from exort.controllers.accel import AccelerationEstimator
from exort.controllers.base import Controller
from exort.controllers.elm import ElmConfig, ElmGains
from exort.model import RobotModel
from exort.trajectory.reference import Reference
from hal.config_section import Section
from hal.types import FloatArray, JointState


class SlidingMode(Controller):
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
        self.friction_compensation = friction_compensation
        self.torque_limit = np.asarray(robot.torque_peak, dtype=float)
        self.rate_limit = np.asarray(robot.torque_rate_limit if rate_limit is None else rate_limit, dtype=float)
        self.accel = AccelerationEstimator(n, accel_cutoff_hz)
        self.elm = ElmGains(elm, n, self.k1, self.k2) if elm is not None else None
        visc = robot.viscous_friction * (1.0 if friction_compensation else 0.0)
        coul = robot.coulomb_friction * (1.0 if friction_compensation else 0.0)
        par = np.zeros((kernels.PARAMS, n))  # the per-joint constants as the compiled law takes them
        for row, value in (
            (kernels.ALPHA1, self.alpha1), (kernels.ALPHA2, self.alpha2),
            (kernels.ALPHA2_GAMMA, self.alpha2 * self.gamma), (kernels.K1, self.k1), (kernels.K2, self.k2),
            (kernels.LOG_K3, np.log(self.k3) if self.k3 is not None else 0.0),
            (kernels.SIGMA_CAP, self.sigma_cap), (kernels.VISCOUS, visc), (kernels.COULOMB, coul),
            (kernels.INV_VC, 1.0 / robot.coulomb_velocity), (kernels.COULOMB_VC, coul / robot.coulomb_velocity),
            (kernels.RATE, self.rate_limit), (kernels.TORQUE, self.torque_limit),
        ):
            par[row] = value
        self._par = par
        self._exponential = self.k3 is not None
        # the ELM's arrays for the compiled step; a constant-gain law passes placeholders it never reads
        self._elm_args: kernels.ElmArgs = (
            np.zeros((1, 5 * n)), np.zeros(1), np.zeros((2, 1, n)), np.zeros((2, n)), np.zeros((2, n)),
            np.zeros((2, n)), np.zeros((2, n)), np.zeros(1), np.zeros(n), np.zeros(n), 0.0, 1.0,
        )
        self.u = np.zeros(n)
        self._period = np.inf  # the shortest positive dt since reset: the control period [s]
        self._m_now = self._u_prev = self.u  # the last update's model q̈ and the u it started from (track)
        self._saturated = np.zeros(n, dtype=bool)
        self._stamp = -1  # stamp_ns of the last measurement the acceleration estimator took
        self._diag: dict[str, FloatArray] = {}

    # ---- the reaching term ------------------------------------------------------------------------
    def reach(self, x: FloatArray, k1: FloatArray, k2: FloatArray) -> FloatArray:
        """K₁ sign(x) + K₂|x|^½ sign(x) [+ (K₃^min(|x|, cap) − 1) sign(x)], per joint (the compiled law's own
        ``kernels.reach_one``)."""
        return kernels.reach(x, k1, k2, self._par, self._exponential)

    # ---- protocol ---------------------------------------------------------------------------------
    def reset(self, state: JointState, ref: Reference) -> None:
        """Clear the integrator, filter and adaptive weights; u starts at the static equivalent torque."""
        de = state.dq - ref.dq
        a0 = ref.ddq - self.alpha1 * de
        self.u = kernels.static_torque(pin.rnea(self.model, self.data, state.q, state.dq, a0), state.dq, self._par)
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
        par = self._par
        if not self.dynamic:
            a, s = kernels.static_acceleration(q, dq, ref.q, ref.dq, ref.ddq, par, self._exponential)
            self.u = kernels.static_torque(pin.rnea(self.model, self.data, q, dq, a), dq, par)
            self._diag = {"s": s}
            return self.u

        # after a late cycle (dt longer than the shortest positive period since reset, i.e. the control
        # period) the command was held through the gap: u and the ELM advance by one period, not by the gap
        # (see track); a cycle in which no time has passed (dt <= 0) advances them by nothing
        if 0.0 < dt < self._period:
            self._period = dt
        h = self._period if dt > 0.0 else 0.0
        model, data = self.model, self.data
        pin.computeABADerivatives(model, data, q, dq, kernels.friction_compensated(self.u, dq, par))
        # a measurement the estimator has already seen (the one reset started from, a repeated sample) is no
        # new velocity: differencing it over dt would read Δq̇ = 0 as a deceleration
        dt_obs = dt if state.stamp_ns != self._stamp else 0.0
        self._stamp = state.stamp_ns
        elm = self.elm
        m_now = data.ddq  # the nominal model's q̈ at the applied torque
        out = kernels.dynamic_law(
            q, dq, ref.q, ref.dq, ref.ddq, ref.dddq, m_now, data.ddq_dq, data.ddq_dv, pin.crba(model, data, q),
            data.Minv, self.u, par, self.gamma, h, self.accel.obs, dt_obs, self.accel.beta(dt_obs), self._exponential,
            elm is not None, *(self._elm_args if elm is None else elm.kernel_args(h)), self._saturated,
        )
        self._m_now, self._u_prev = m_now, self.u
        self.u = out[kernels.OUT_U]
        self._diag = {"s": out[kernels.OUT_S], "sigma": out[kernels.OUT_SIGMA], "u_dot": out[kernels.OUT_U_DOT]}
        if elm is not None:
            elm.gains = out[kernels.OUT_K1: kernels.OUT_K2 + 1]
            self._diag["K1"] = out[kernels.OUT_K1]
            self._diag["K2"] = out[kernels.OUT_K2]
        return self.u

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
