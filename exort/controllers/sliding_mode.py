"""The paper's sliding-mode family, one implementation (rows ``smc``, ``dsmc``, ``dsmc_exp``,
``dtsmc_exp`` and ``adtsmc_exp`` are configurations of it, see ``configs/controllers/``).

With e = q − q_d: surfaces s = ė + α₁e and σ = ṡ + α₂|s|^γ sign(s) (eq. 6-7, 0 < γ < 2). ``law: static``
(row ``smc``) sets u = M(q̈_d − α₁ė − reach(s)) + h + f with the printed reach(x) = K₁ sign x + K₂|x|^½ sign x
[+ (K₃^min(|x|, cap) − 1) sign x]. ``law: dynamic`` sets u̇ so that σ̇ = −reach(σ), u = ∫u̇ (q̈ from the
observer ``accel``, the model's analytic derivatives, from ``elm`` ELM gains and a learned disturbance Δ̂
subtracted with the reaching term). Its reaching term respects the drive (``bounded: true``, the default):
K₁, K₂ act through a boundary layer of width φ with slope λ = ``reach_pole`` at 0, (K₁ + K₂√φ)/φ = λ (φ
follows the gains, so raising α and λ keeps the loop's own pole); reach(σ_j) + Δ̂_j is clamped to
ρ_j = κR_j/M_jj (κ = ``reach_share``, R the torque-rate limit), so the term adds at most Σ_k |M_jk| ρ_k to
u̇_j whatever σ; the exponent's cap is the smaller of ln(1 + κR_j/M_jj(0))/ln K₃ and the sampled step's
ln((1/h − λ)/ln K₃)/ln K₃ (``sampled_sigma_cap``). u = w + f(q̇): the nominal friction is added at the
measured velocity, not integrated. Anti-windup: u within ±peak torque after each step, the written torque
taken back by ``track``. Shaped approach (``approach: shaped``, the bounded law's default): after a reset the
law tracks q_d + δ, δ a time-optimal jerk-limited offset from the measured error to 0 with |δ̈_j|, |δ⃛_j|
within shares of τ_peak and R on M(q₀) (``approach``), so σ₀ ≈ 0 instead of α₂|s₀|^γ (≈ α₁α₂e₀, which the
budget ρ takes α₁α₂|e₀|/ρ to reach); s and σ are then those of q − q_r. Derivations: ``docs/controllers.md``.

Units: rad, rad/s, rad/s², N·m; α₁, α₂, λ in 1/s; K₁, K₂ in rad/s² (static law) or rad/s³ (dynamic law).
Real-time safe ``update``: for the dynamic law one ``computeABADerivatives`` and one ``crba`` around two
compiled calls (``kernels.friction_compensated``, ``kernels.dynamic_law``; during the approach a third,
``approach.shifted_reference``), for the static law one RNEA between two. Either law's outputs (u, the
diagnostics, the ELM's outputs) are rows of two preallocated tables used in turn: ``update``'s torque and
``diagnostics()`` are rewritten two updates later (copy them to keep them), and the law allocates no array of
its own (Pinocchio's bindings return copies).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exort.controllers import kernels
from exort.controllers.accel import AccelerationEstimator
from exort.controllers.approach import ShapedApproach
from exort.controllers.base import ModelBased, per_joint
from exort.controllers.elm import Elm, ElmConfig
from exort.model import RobotModel
from exort.trajectory.reference import Reference
from hal.config_section import Section
from hal.types import FloatArray, JointState

#: the shaped approach's default torque and rate shares (``approach.ShapedApproach``), chosen by the sweep in
#: docs/reproduction.md ("The shaped approach"): the largest torque share with no failure on S2 at 10 Hz
APPROACH_TORQUE_SHARE = 0.4
APPROACH_RATE_SHARE = 0.75
#: relative rounding allowed in the boundary layer's slope (K₁ + K₂√φ)/φ = λ when the approach asks whether σ₀
#: lies in the linear layer (``SlidingMode.start_approach``)
LAYER_ROUNDING = 1e-9


def _check_law(dynamic: bool, gamma: float, k3: FloatArray | None, reach_share: float | None,
               approach: tuple[float, float] | None) -> None:
    """Refuse a law ``SlidingMode`` cannot run (ValueError naming the argument)."""
    if not 0.0 < gamma < 2.0:
        raise ValueError(f"gamma must be in (0, 2), got {gamma}")
    if k3 is not None and not np.all(np.asarray(k3) > 1.0):
        raise ValueError(f"k3 must be > 1, got {k3}")
    if reach_share is not None and not 0.0 < reach_share <= 1.0:
        raise ValueError(f"reach_share must be in (0, 1], got {reach_share}")
    if approach is not None and (reach_share is None or not dynamic):
        raise ValueError("a shaped approach needs the dynamic law with a reach_share")


def _unused_elm_args(n: int) -> kernels.ElmArgs:
    """Placeholders for the ELM's arrays of the compiled step, which a constant-gain law never reads."""
    return (
        np.zeros((1, 5 * n)), np.zeros(1), np.zeros((2, 1, n)), np.zeros((2, n)), np.zeros((2, n)),
        np.zeros((2, n)), np.zeros((2, n)), np.zeros((2, 1)), np.zeros(n), np.zeros(n), np.zeros((1, n)), np.zeros(n),
        0.0, 1.0, 0.0, 1.0,
    )


class SlidingMode(ModelBased):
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
        reach_pole: slope of the reaching term at 0 [1/s] per joint (its boundary layer), or None for the
            printed sign law.
        reach_share: share of the torque-rate limit the reaching term may take (0, 1], or None for no bound.
        approach: the shaped approach's (torque share, rate share) (``approach.ShapedApproach``, needs
            ``reach_share``), or None to track q_d from the start.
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
        sigma_cap: FloatArray | float,
        elm: ElmConfig | None = None,
        accel_cutoff_hz: float = 40.0,
        friction_compensation: bool = True,
        rate_limit: FloatArray | None = None,
        reach_pole: FloatArray | None = None,
        reach_share: float | None = None,
        approach: tuple[float, float] | None = None,
    ) -> None:
        _check_law(dynamic, gamma, k3, reach_share, approach)
        super().__init__(robot, name)
        n = self.n
        self.dynamic = dynamic
        self.alpha1 = per_joint(alpha1, n)
        self.alpha2 = per_joint(alpha2, n)
        self.gamma = float(gamma)
        self.k1 = per_joint(k1, n)
        self.k2 = per_joint(k2, n)
        self.k3 = None if k3 is None else per_joint(k3, n)
        self.sigma_cap = per_joint(sigma_cap, n)
        self.reach_pole = per_joint(0.0 if reach_pole is None else reach_pole, n)
        self.reach_share = reach_share
        self.friction_compensation = friction_compensation
        self.torque_limit = np.asarray(robot.torque_peak, dtype=float)
        self.rate_limit = np.asarray(robot.torque_rate_limit if rate_limit is None else rate_limit, dtype=float)
        #: the reaching term's torque-rate budget [N·m/s] per joint (inf: unbounded, the printed law)
        self.reach_budget = self.rate_limit * (np.inf if reach_share is None else reach_share)
        self.accel = AccelerationEstimator(n, accel_cutoff_hz)
        self.approach = None if approach is None else ShapedApproach(self.torque_limit, self.rate_limit, *approach)
        self.elm = Elm(elm, n, self.k1, self.k2) if elm is not None else None
        self._par = self._kernel_params()
        self._exponential = self.k3 is not None
        self._elm_args = _unused_elm_args(n)
        self.u = np.zeros(n)
        self._friction = np.zeros(n)  # the nominal friction in the last command u [N·m] (kernels.integrate)
        self._period = np.inf  # the shortest positive dt since reset: the control period [s]
        self._m_now = self._u_prev = self.u  # the last update's model q̈ and the u it started from (track)
        self._saturated = np.zeros(n, dtype=bool)
        self._clamped = np.zeros(n, dtype=bool)  # joints whose reaching term was on its budget (kernels.jerk_demand)
        self._stamp = -1  # stamp_ns of the last measurement the acceleration estimator took
        self._diag: dict[str, FloatArray] = {}
        self._make_work_arrays(n)

    def _make_work_arrays(self, n: int) -> None:
        """The arrays ``update`` writes into, so that it allocates none."""
        self._m_now_buf = np.zeros(n)  # the dynamic law's m_now, copied from data.ddq
        self._rigid_tau = np.zeros(n)  # the dynamic law's u − f(q̇), the torque on the rigid body [N·m]
        self._work = np.zeros((kernels.WORK_ROWS, n))  # the dynamic law's intermediate vectors
        self._accel_cmd = np.zeros(n)  # the static law's commanded q̈ [rad/s²]
        #: the two output tables, used in turn (the dynamic law's one being written never holds the u it reads),
        #: each with its u row, its ELM gains rows and its diagnostics dict (views, made once)
        self._outs = (np.zeros((kernels.OUT_ROWS, n)), np.zeros((kernels.OUT_ROWS, n)))
        self._views = tuple(self._out_views(out) for out in self._outs)
        self._turn = 0

    def _out_views(self, out: FloatArray) -> tuple[FloatArray, FloatArray, dict[str, FloatArray]]:
        """(u, the ELM's outputs K̂₁, K̂₂, Δ̂, the diagnostics) of one output table: views into it."""
        diag = {"s": out[kernels.OUT_S]}
        if self.dynamic:
            diag.update(sigma=out[kernels.OUT_SIGMA], u_dot=out[kernels.OUT_U_DOT])
        if self.elm is not None:
            diag.update(K1=out[kernels.OUT_K1], K2=out[kernels.OUT_K2])
            if self.elm.cfg.disturbance_rate > 0.0:
                diag.update(d_hat=out[kernels.OUT_D_HAT])
        return out[kernels.OUT_U], out[kernels.OUT_K1: kernels.OUT_D_HAT + 1], diag

    def _kernel_params(self) -> FloatArray:
        """The per-joint constants as the compiled law takes them: ``par`` (kernels.PARAMS, n)."""
        robot = self.robot
        on = 1.0 if self.friction_compensation else 0.0
        visc, coul = robot.viscous_friction * on, robot.coulomb_friction * on
        par = np.zeros((kernels.PARAMS, self.n))
        for row, value in (
            (kernels.ALPHA1, self.alpha1), (kernels.ALPHA2, self.alpha2),
            (kernels.ALPHA2_GAMMA, self.alpha2 * self.gamma), (kernels.K1, self.k1), (kernels.K2, self.k2),
            (kernels.LOG_K3, np.log(self.k3) if self.k3 is not None else 0.0),
            (kernels.SIGMA_CAP, self.sigma_cap), (kernels.VISCOUS, visc), (kernels.COULOMB, coul),
            (kernels.INV_VC, 1.0 / robot.coulomb_velocity), (kernels.COULOMB_VC, coul / robot.coulomb_velocity),
            (kernels.RATE, self.rate_limit), (kernels.TORQUE, self.torque_limit),
            (kernels.REACH_POLE, self.reach_pole), (kernels.REACH_BUDGET, self.reach_budget),
        ):
            par[row] = value
        return par

    # ---- the reaching term ------------------------------------------------------------------------
    def reach(self, x: FloatArray, k1: FloatArray, k2: FloatArray) -> FloatArray:
        """The reaching term per joint, before the torque-rate clamp (the compiled law's own
        ``kernels.reach_one``): the printed K₁ sign x + K₂|x|^½ sign x [+ (K₃^min(|x|, cap) − 1) sign x], or
        with ``reach_pole`` its switching part inside the boundary layer (module docstring)."""
        return kernels.reach(x, k1, k2, self._par, self._exponential)

    # ---- protocol ---------------------------------------------------------------------------------
    def reset(self, state: JointState, ref: Reference) -> None:
        """Clear the integrator, filter and adaptive weights; u starts at the static equivalent torque (of the
        shaped reference, with a shaped approach: ``start_approach``)."""
        self._par[kernels.SIGMA_CAP] = self.sigma_cap  # until the first step gives the period (sampled_sigma_cap)
        if self.approach is not None:
            ref = self.start_approach(state, ref)
        de = state.dq - ref.dq
        a0 = ref.ddq - self.alpha1 * de
        self.u = np.empty(self.n)
        kernels.static_torque(pin.rnea(self.model, self.data, state.q, state.dq, a0), state.dq, self._par, self.u)
        self._saturated = np.abs(self.u) >= self.torque_limit
        self._clamped[...] = False
        rigid = np.empty(self.n)
        kernels.friction_compensated(np.zeros(self.n), state.dq, self._par, rigid)
        self._friction = -rigid
        self._period = np.inf
        self.accel.reset(state.dq, a0)  # the model's q̈ under u0 (exact unless u0 was clipped)
        self._stamp = state.stamp_ns  # the measurement the estimator has differenced up to
        # the diagnostics at the start, in the output table the next update does not write: s, σ = u̇ = 0 and the
        # ELM's initial outputs, under the keys ``_out_views`` gives every step
        out = self._outs[self._turn]
        out[kernels.OUT_S] = de + self.alpha1 * (state.q - ref.q)
        out[kernels.OUT_SIGMA] = out[kernels.OUT_U_DOT] = 0.0
        if self.elm is not None:
            self.elm.reset()
            out[kernels.OUT_K1: kernels.OUT_D_HAT + 1] = self.elm.outputs
        self._diag = self._views[self._turn][2]

    def start_approach(self, state: JointState, ref: Reference) -> Reference:
        """Plan the shaped approach from the measured state and return the reference at its start (q_r = q).

        Only the joints on which the unshaped law would reach σ = 0 slower than at its own pole λ are shaped:
        min(|reach(σ₀_j)|, ρ_j) < λ_j|σ₀_j| (outside the boundary layer, or on the budget ρ_j = κR_j/M_jj(q₀)),
        with the unshaped σ₀ = α₂|s₀|^γ sign s₀ (u starts at the static equivalent torque, so ṡ₀ = 0). Inside
        the layer and the budget σ falls at λ anyway, and sensor noise at a start on the reference moves nothing.
        """
        assert self.approach is not None
        e0, de0 = state.q - ref.q, state.dq - ref.dq
        s0 = de0 + self.alpha1 * e0
        sigma0 = self.alpha2 * np.abs(s0) ** self.gamma * np.sign(s0)
        mass = self.robot.mass_matrix(state.q)
        speed = np.minimum(np.abs(self.reach(sigma0, self.k1, self.k2)), self.reach_budget / np.diag(mass))
        slow = speed < (1.0 - LAYER_ROUNDING) * self.reach_pole * np.abs(sigma0)
        self.approach.start(np.where(slow, e0, 0.0), np.where(slow, de0, 0.0), mass)
        return self.approach.shift(ref, 0.0)

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        """One control step; returns the torque command [N·m] (within ±peak torque)."""
        q = state.q
        dq = state.dq
        par = self._par
        if not self.dynamic:
            self._turn = turn = 1 - self._turn
            u, _, diag = self._views[turn]
            a = self._accel_cmd
            kernels.static_acceleration(q, dq, ref.q, ref.dq, ref.ddq, par, self._exponential, a, diag["s"])
            kernels.static_torque(pin.rnea(self.model, self.data, q, dq, a), dq, par, u)
            self.u, self._diag = u, diag
            return u

        if self.approach is not None:
            ref = self.approach.shift(ref, dt)
        # after a late cycle (dt longer than the shortest positive period since reset, i.e. the control
        # period) the command was held through the gap: u and the ELM advance by one period, not by the gap
        # (see track); a cycle in which no time has passed (dt <= 0) advances them by nothing
        if 0.0 < dt < self._period:
            self._period = dt
            if self.reach_share is not None and self.k3 is not None:
                par[kernels.SIGMA_CAP] = np.minimum(self.sigma_cap, sampled_sigma_cap(self.k3, self.reach_pole, dt))
        h = self._period if dt > 0.0 else 0.0
        model, data = self.model, self.data
        kernels.friction_compensated(self.u, dq, par, self._rigid_tau)
        pin.computeABADerivatives(model, data, q, dq, self._rigid_tau)
        # a measurement the estimator has already seen (the one reset started from, a repeated sample) is no
        # new velocity: differencing it over dt would read Δq̇ = 0 as a deceleration
        dt_obs = dt if state.stamp_ns != self._stamp else 0.0
        self._stamp = state.stamp_ns
        elm = self.elm
        # nothing is learned during the shaped approach, a one-off transient (docs/controllers.md)
        elm_args = self._elm_args if elm is None else elm.kernel_args(h, not (self.approach and self.approach.running))
        m_now = self._m_now_buf
        m_now[...] = data.ddq  # the nominal model's q̈ at the applied torque
        self._turn = turn = 1 - self._turn
        kernels.dynamic_law(
            q, dq, ref.q, ref.dq, ref.ddq, ref.dddq, m_now, data.ddq_dq, data.ddq_dv, pin.crba(model, data, q),
            data.Minv, self.u, par, self.gamma, h, self.accel.obs, dt_obs, self.accel.beta(dt_obs), self._exponential,
            elm is not None, *elm_args, self._saturated,
            self._clamped, self._friction, self._outs[turn], self._work,
        )
        self._m_now, self._u_prev = m_now, self.u
        self.u, outputs, self._diag = self._views[turn]
        if elm is not None:
            elm.outputs = outputs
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
        self.u[...] = applied

    def diagnostics(self) -> dict[str, FloatArray]:
        """The last step's surfaces (``s``, ``sigma``), ``u_dot`` [N·m/s] and ELM gains ``K1``, ``K2``.

        The dynamic law's arrays are rewritten two updates later (the module docstring): copy them to keep them.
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
        pole, share, sigma_cap = _reaching_config(robot, params, dynamic, alpha1, alpha2, k3)
        approach = _approach_config(params, share is not None)
        elm_cfg = None
        if params.choice("gains", ("constant", "elm"), "constant") == "elm":
            if not dynamic:
                raise params.error("gains", "ELM gains need law: dynamic")
            elm_cfg = ElmConfig.from_section(params.section("elm"), n)
            _check_disturbance(params, elm_cfg, pole)
        accel = params.number("accel_cutoff_hz", 40.0, lo=1e-3) if dynamic else 40.0
        friction = params.take("friction_compensation", bool, True)
        rate = params.vector("rate_limit", n, None)
        params.done()
        for key, arr in (("alpha1", alpha1), ("alpha2", alpha2), ("k1", k1), ("k2", k2)):
            params.require(key, arr, 0.0, strict=key == "alpha1", joints=robot.joint_names)
        if rate is not None:
            params.require("rate_limit", rate, 0.0, strict=True, joints=robot.joint_names)
        return cls(robot, name, dynamic=dynamic, alpha1=alpha1, alpha2=alpha2, gamma=gamma, k1=k1, k2=k2, k3=k3,
                   sigma_cap=sigma_cap, elm=elm_cfg, accel_cutoff_hz=accel, friction_compensation=friction,
                   rate_limit=rate, reach_pole=pole, reach_share=share, approach=approach)


def disturbance_limit(reach_pole: FloatArray | float) -> float:
    """The largest rate Γ [1/s²] of the ELM's learned disturbance: λ²/4 for the smallest reaching pole λ, where
    its loop s² + λs + Γ on unit features is critically damped (docs/controllers.md)."""
    return float(np.min(np.asarray(reach_pole, dtype=float))) ** 2 / 4.0


def derived_sigma_cap(robot: RobotModel, budget: FloatArray, k3: FloatArray) -> FloatArray:
    """The cap of |σ| in K₃^|σ| at which the exponential term alone reaches the reaching budget [N·m/s] on
    the joint's own inertia at q = 0: K₃^cap − 1 = budget / M_jj(0), i.e. cap = ln(1 + budget/M_jj)/ln K₃."""
    inertia = np.diag(robot.mass_matrix(np.zeros(robot.n)))
    return np.asarray(np.log1p(budget / inertia) / np.log(k3), dtype=float)


def sampled_sigma_cap(k3: FloatArray, pole: FloatArray, h: float) -> FloatArray:
    """The cap of |σ| in K₃^|σ| under which the sampled reaching step does not overshoot at period h [s].

    σ_{k+1} = σ_k − h·reach(σ_k) moves σ towards 0 without crossing it while h·reach(σ)/σ ≤ 1. The boundary
    layer's part has secant slope ≤ λ (``reach_pole``), the convex exponential part ≤ its tangent
    ln K₃·K₃^cap at the cap, so h(λ + ln K₃·K₃^cap) ≤ 1 gives cap = ln((1/h − λ)/ln K₃)/ln K₃ (0: no
    exponential term, when 1/h − λ ≤ ln K₃). Past the cap the term is constant, as under the budget's cap.
    """
    log_k3 = np.log(k3)
    room = np.maximum((1.0 / h - pole) / log_k3, 1.0)
    return np.asarray(np.log(room) / log_k3, dtype=float)


def _reaching_config(robot: RobotModel, params: Section, dynamic: bool, alpha1: FloatArray, alpha2: FloatArray,
                     k3: FloatArray | None) -> tuple[FloatArray | None, float | None, FloatArray]:
    """The reaching term's ``reach_pole`` [1/s], ``reach_share`` and σ cap from a dynamic law's params.

    ``bounded: true`` (the default): boundary layer of slope ``reach_pole`` (default 3·max(α₁, α₂)), the
    term within ``reach_share`` (default 0.5) of the torque-rate limit, the cap by ``derived_sigma_cap``
    unless ``sigma_cap`` is given. ``bounded: false``: the printed sign law, unbounded, cap 30 by default.
    The static law (row ``smc``) takes only ``sigma_cap``.
    """
    bounded = params.take("bounded", bool, True) if dynamic else False
    if not bounded:
        return None, None, np.full(robot.n, params.number("sigma_cap", 30.0, lo=1e-9) if k3 is not None else 30.0)
    pole = params.vector("reach_pole", robot.n, 3.0 * np.maximum(alpha1, alpha2))
    params.require("reach_pole", pole, 0.0, strict=True, joints=robot.joint_names)
    share = params.number("reach_share", 0.5, lo=1e-6, hi=1.0)
    if k3 is None:
        return pole, share, np.full(robot.n, 30.0)
    rate = np.asarray(robot.torque_rate_limit, dtype=float) * share
    cap = params.vector("sigma_cap", robot.n, None)
    return pole, share, derived_sigma_cap(robot, rate, k3) if cap is None else cap


def _check_disturbance(params: Section, elm: ElmConfig, pole: FloatArray | None) -> None:
    """Refuse a learned disturbance without the bounded law, or faster than ``disturbance_limit``."""
    if elm.disturbance_rate == 0.0:
        return
    if pole is None:
        raise params.error("elm", "disturbance_rate needs the bounded law (bounded: true)")
    limit = disturbance_limit(pole)
    if elm.disturbance_rate > limit * (1.0 + 1e-9):
        raise params.error("elm", f"disturbance_rate {elm.disturbance_rate:g} exceeds reach_pole²/4 = {limit:g}, "
                                  "where the learned loop is critically damped; lower it or raise reach_pole")


def _approach_config(params: Section, bounded: bool) -> tuple[float, float] | None:
    """The shaped approach's (torque share, rate share) from a dynamic law's params, or None.

    ``approach: shaped`` (the default of the bounded law) with ``approach_torque_share`` and
    ``approach_rate_share`` in (0, 1] (defaults ``APPROACH_TORQUE_SHARE``, ``APPROACH_RATE_SHARE``);
    ``approach: none`` tracks q_d from the start. The unbounded (``bounded: false``) and static laws track q_d
    and take none of these keys (``done`` refuses them).
    """
    if not bounded:
        return None
    if params.choice("approach", ("shaped", "none"), "shaped") == "none":
        return None
    return (params.number("approach_torque_share", APPROACH_TORQUE_SHARE, lo=1e-6, hi=1.0),
            params.number("approach_rate_share", APPROACH_RATE_SHARE, lo=1e-6, hi=1.0))
