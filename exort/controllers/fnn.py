"""``asmc_fnn``: adaptive sliding-mode control with a fuzzy neural network, the paper's comparison row.

Our own design in the spirit of the paper's reference [27] (Mushage et al., Nonlinear Dynamics 2017),
which the paper does not detail: with s = ė + α₁e and the nominal model M, h, f::

    u = M (q̈_d − α₁ ė − f̂ − k_s s − k_r tanh(s/φ)) + h(q, q̇) + f(q̇)

where f̂ᵢ = θᵢᵀξᵢ is one fuzzy neural network per joint (Gaussian memberships of eᵢ, ėᵢ, 9 product rules,
normalised firing strengths ξ) whose consequent weights adapt as θ̇ᵢ = Γᵢ ξᵢ sᵢ − λ θᵢ, clipped to
±θ_max. The boundary layer φ keeps u continuous near s = 0. The layers, the Lyapunov argument and the
source are in ``docs/controllers.md``.

Units: k_s 1/s; k_r, θ, f̂ rad/s²; Γ (rad/s²)/(rad/s)/s; φ rad/s.
Real-time safe: one RNEA pass between two compiled calls (``fnn_kernels.fnn_acceleration``, ``fnn_kernels.fnn_torque``)
that write into two preallocated output tables used in turn: ``update``'s torque and ``diagnostics()`` are
rewritten two updates later (copy them to keep them), and the law allocates no array of its own.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exort.controllers import fnn_kernels
from exort.controllers.base import ModelBased, per_joint
from exort.model import RobotModel
from exort.trajectory.reference import Reference
from hal.config_section import Section
from hal.types import FloatArray, JointState


class AsmcFnn(ModelBased):
    """Adaptive SMC with a per-joint fuzzy neural network (see the module docstring)."""

    def __init__(
        self,
        robot: RobotModel,
        name: str,
        *,
        alpha1: FloatArray,
        k_s: FloatArray,
        k_r: FloatArray,
        phi: float,
        gamma_w: FloatArray,
        leakage: float,
        theta_max: FloatArray,
        e_scale: float,
        de_scale: float,
        width: float,
        friction_compensation: bool = True,
    ) -> None:
        super().__init__(robot, name)
        n = self.n
        self.alpha1 = per_joint(alpha1, n)
        self.k_s = per_joint(k_s, n)
        self.k_r = per_joint(k_r, n)
        self.phi = float(phi)
        self.gamma_w = per_joint(gamma_w, n)
        self.leakage = float(leakage)
        self.theta_max = per_joint(theta_max, n)
        self._inv_e, self._inv_de = 1.0 / e_scale, 1.0 / de_scale
        self._inv_width = 1.0 / width
        self.friction_compensation = friction_compensation
        self.torque_limit = np.asarray(robot.torque_peak, dtype=float)
        on = 1.0 if friction_compensation else 0.0
        par = np.zeros((fnn_kernels.FNN_PARAMS, n))  # the per-joint constants as the compiled law takes them
        for row, value in (
            (fnn_kernels.FNN_ALPHA1, self.alpha1), (fnn_kernels.FNN_K_S, self.k_s), (fnn_kernels.FNN_K_R, self.k_r),
            (fnn_kernels.FNN_GAMMA_W, self.gamma_w), (fnn_kernels.FNN_THETA_MAX, self.theta_max),
            (fnn_kernels.FNN_VISCOUS, on * robot.viscous_friction),
            (fnn_kernels.FNN_COULOMB, on * robot.coulomb_friction),
            (fnn_kernels.FNN_VC, robot.coulomb_velocity), (fnn_kernels.FNN_TORQUE, self.torque_limit),
        ):
            par[row] = value
        self._par = par
        self.theta = np.zeros((n, len(fnn_kernels.FNN_CENTRES) ** 2))
        self._xi = np.zeros_like(self.theta)  # ξ of the last step (overwritten by each update)
        self._diag: dict[str, FloatArray] = {}
        #: two output tables (fnn_kernels.FNN_OUT_ROWS, n) used in turn, each as (table, its a row, its u row, the
        #: diagnostics: views of its s and f̂ rows), made once
        self._tables = tuple(self._table(np.zeros((fnn_kernels.FNN_OUT_ROWS, n))) for _ in range(2))
        self._turn = 0

    @staticmethod
    def _table(out: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, dict[str, FloatArray]]:
        """An output table with its a and u rows and its diagnostics dict (views into it)."""
        diag = {"s": out[fnn_kernels.FNN_S], "f_hat": out[fnn_kernels.FNN_F_HAT]}
        return out, out[fnn_kernels.FNN_A], out[fnn_kernels.FNN_U], diag

    def firing(self, e: FloatArray, de: FloatArray) -> FloatArray:
        """Normalised rule firing strengths ξ, shape (n, 9) (a new array)."""
        xi = np.empty_like(self.theta)
        fnn_kernels.fnn_firing(np.asarray(e, dtype=float), np.asarray(de, dtype=float), self._inv_e, self._inv_de,
                               self._inv_width, xi)
        return xi

    def reset(self, state: JointState, ref: Reference) -> None:
        """Consequent weights back to zero (no learned uncertainty)."""
        self.theta = np.zeros_like(self.theta)
        self._diag = {"s": state.dq - ref.dq + self.alpha1 * (state.q - ref.q), "f_hat": np.zeros(self.n)}

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        """One control step; returns the torque command [N·m] (within ±peak torque)."""
        q, dq, xi = state.q, state.dq, self._xi
        self._turn = turn = 1 - self._turn
        out, a, u, diag = self._tables[turn]
        fnn_kernels.fnn_acceleration(q, dq, ref.q, ref.dq, ref.ddq, self.theta, self._par, self.phi, self._inv_e,
                                     self._inv_de, self._inv_width, xi, out)
        tau = pin.rnea(self.model, self.data, q, dq, a)
        fnn_kernels.fnn_torque(tau, dq, diag["s"], xi, self.theta, self._par, self.leakage, dt, u)
        self._diag = diag
        return u

    def diagnostics(self) -> dict[str, FloatArray]:
        """``s`` [rad/s] and the FNN's uncertainty estimate ``f_hat`` [rad/s²] of the last step."""
        return self._diag

    @classmethod
    def from_config(cls, robot: RobotModel, params: Section, name: str) -> AsmcFnn:
        """Build from the ``params`` of a ``type: fnn`` controller YAML (keys as the __init__ args)."""
        n = robot.n
        ctl = cls(
            robot,
            name,
            alpha1=params.vector("alpha1", n),
            k_s=params.vector("k_s", n),
            k_r=params.vector("k_r", n),
            phi=params.number("phi", 0.05, lo=1e-6),
            gamma_w=params.vector("gamma_w", n),
            leakage=params.number("leakage", 0.0, lo=0.0),
            theta_max=params.vector("theta_max", n),
            e_scale=params.number("e_scale", 0.5, lo=1e-9),
            de_scale=params.number("de_scale", 1.0, lo=1e-9),
            width=params.number("width", 0.6, lo=1e-6),
            friction_compensation=params.take("friction_compensation", bool, True),
        )
        params.done()
        for key, arr in (("alpha1", ctl.alpha1), ("k_s", ctl.k_s), ("k_r", ctl.k_r), ("gamma_w", ctl.gamma_w),
                         ("theta_max", ctl.theta_max)):
            params.require(key, arr, 0.0, strict=key == "alpha1", joints=robot.joint_names)
        return ctl
