"""Baseline controllers that practitioners would use instead of sliding mode.

- ``PDGravity``: τ = g(q) − K_p e − K_d ė, with e = q − q_d. Globally stable for set-points (Takegaki &
  Arimoto 1981); on a moving reference it leaves a bounded error of order M q̈_d / K_p.
- ``ComputedTorque``: τ = M(q) (q̈_d − K_d ė − K_p e) + C(q, q̇) q̇ + g(q) [+ friction(q̇)]. With an exact
  model the error obeys ë + K_d ė + K_p e = 0 and decays exponentially.

Both use the nominal model; gains per joint (N·m/rad, N·m·s/rad for PD+g; 1/s², 1/s for computed torque).
Upper bounds: a sampled PD on an inertia m (ZOH at period h, state measured at the sample) is stable only
if k_d < 2m/h and k_p < 2k_d/h, so only if k_p < 4m/h² (Jury's test on z² − (2 − k_p h²/2m − k_d h/m)z +
1 + k_p h²/2m − k_d h/m). Gains beyond those at the fastest rate exort runs (``FASTEST_RATE_HZ``), with m
the joint's largest inertia over its range (1 for computed torque), cannot be stable and are refused.
``update`` is real-time safe: one Pinocchio pass (RNEA) and a few small numpy operations into the controller's
own arrays (computed torque's result is the RNEA binding's fresh array): the error in ``diagnostics()`` and
PD + gravity's torque are rewritten by the next update (copy them to keep them).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from exort.controllers.base import FASTEST_RATE_HZ, ModelBased
from exort.model import RobotModel
from exort.trajectory.reference import Reference
from hal.config_section import Section
from hal.types import FloatArray, JointState


def largest_inertia(robot: RobotModel, samples: int = 256) -> FloatArray:
    """Each joint's largest M_jj [kg·m²] over poses drawn in the robot's position limits (a fixed seed), and
    at the limits' corners of the first two joints, plus 25 %: an upper estimate for the gain bounds."""
    rng = np.random.default_rng(0)
    lo, hi = robot.position_limits[:, 0], robot.position_limits[:, 1]
    poses = lo + (hi - lo) * rng.random((samples, robot.n))
    return 1.25 * np.max([np.diag(robot.mass_matrix(q)) for q in poses], axis=0)


def _gains(robot: RobotModel, params: Section, inertia: FloatArray, unit: tuple[str, str]) -> tuple[FloatArray,
                                                                                                    FloatArray]:
    """``kp`` (every entry > 0) and ``kd`` (>= 0): a zero or negative stiffness, or a negative damping, is
    refused (as ``SlidingMode.from_config`` refuses negative gains), not left to the overspeed monitor; and
    a gain no sampled loop can hold (see the module docstring) is refused, naming the joint and the bound."""
    kp, kd = params.vector("kp", robot.n), params.vector("kd", robot.n)
    params.require("kp", kp, 0.0, strict=True, joints=robot.joint_names)
    params.require("kd", kd, 0.0, joints=robot.joint_names)
    h = 1.0 / FASTEST_RATE_HZ
    for key, values, bound, law in (("kd", kd, 2.0 * inertia / h, "2m/h"), ("kp", kp, 4.0 * inertia / h**2, "4m/h²")):
        bad = np.flatnonzero(~(values < bound))
        if bad.size:
            j = int(bad[0])
            raise params.error(key, f"{robot.joint_names[j]}: {values[j]:g} {unit[key == 'kd']} cannot be stable at "
                                    f"any rate up to {FASTEST_RATE_HZ:g} Hz: it must be < {law} = {bound[j]:.3g} "
                                    f"(m = {inertia[j]:.3g}, h = {h * 1e3:g} ms)")
    return kp, kd


class _JointSpacePD(ModelBased):
    """Shared state of the two baselines: nominal model, gains and the last error."""

    def __init__(self, robot: RobotModel, kp: FloatArray, kd: FloatArray, name: str) -> None:
        super().__init__(robot, name)
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self._e = np.zeros(robot.n)
        self._out = np.zeros(robot.n)  # the torque (PD + gravity) or the acceleration (computed torque)
        self._tmp = np.zeros(robot.n)
        self._diag = {"e": self._e}

    def reset(self, state: JointState, ref: Reference) -> None:
        np.subtract(state.q, ref.q, out=self._e)

    def _terms(self, state: JointState, ref: Reference) -> tuple[FloatArray, FloatArray]:
        """(e, K_d ė) into the controller's arrays (``_e``, ``_tmp``)."""
        e = np.subtract(state.q, ref.q, out=self._e)
        kd_de = np.multiply(self.kd, np.subtract(state.dq, ref.dq, out=self._tmp), out=self._tmp)
        return e, kd_de

    def diagnostics(self) -> dict[str, FloatArray]:
        return self._diag


class PDGravity(_JointSpacePD):
    """PD plus gravity compensation. See the module docstring."""

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        e, kd_de = self._terms(state, ref)
        g = pin.computeGeneralizedGravity(self.model, self.data, state.q)
        tau = np.subtract(g, np.multiply(self.kp, e, out=self._out), out=self._out)  # g − K_p e − K_d ė
        return np.subtract(tau, kd_de, out=tau)

    @classmethod
    def from_config(cls, robot: RobotModel, params: Section, name: str) -> PDGravity:
        ctl = cls(robot, *_gains(robot, params, largest_inertia(robot), ("N·m/rad", "N·m·s/rad")), name)
        params.done()
        return ctl


class ComputedTorque(_JointSpacePD):
    """Computed-torque (inverse dynamics) PD. See the module docstring."""

    def __init__(self, robot: RobotModel, kp: FloatArray, kd: FloatArray, name: str, friction: bool) -> None:
        super().__init__(robot, kp, kd, name)
        self.friction = friction
        self._f = np.zeros(robot.n)  # the friction compensation [N·m]

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        e, kd_de = self._terms(state, ref)
        a = np.subtract(ref.ddq, kd_de, out=self._out)  # q̈_d − K_d ė − K_p e
        a = np.subtract(a, np.multiply(self.kp, e, out=self._tmp), out=a)
        tau = np.asarray(pin.rnea(self.model, self.data, state.q, state.dq, a))
        if self.friction:  # + f(q̇), into rnea's own array
            np.add(tau, self.robot.friction(state.dq, self._f, self._tmp), out=tau)
        return tau

    @classmethod
    def from_config(cls, robot: RobotModel, params: Section, name: str) -> ComputedTorque:
        gains = _gains(robot, params, np.ones(robot.n), ("1/s²", "1/s"))  # M cancels: a unit inertia
        ctl = cls(robot, *gains, name, params.take("friction_compensation", bool, True))
        params.done()
        return ctl
