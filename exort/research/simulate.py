"""Lockstep research simulation: one controller, one scenario, no safety supervisor.

The loop is DESIGN.md's cycle with the ``PassThroughSupervisor`` (actuator peak-torque clamp only),
because the paper's scenarios leave the human range of motion on purpose. Therapy sessions use the
supervised ``exort.loop.control_loop`` instead. A run stops early, marked ``diverged``, when the state stops being
finite, any joint error exceeds ``DIVERGENCE_RAD``, or the law returns a non-finite torque (the
pass-through supervisor would write torque off with the brakes on, freezing the arm: not a run to score).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from drivers.sim_backend.driver import SimJointInterface
from exort.controllers import make_controller
from exort.controllers.base import Controller
from exort.model import RobotModel, load_robot
from exort.research.progress import Progress
from exort.research.scenario import Scenario, build_plant
from hal.types import FloatArray
from safety.verdict import PassThroughSupervisor

#: a joint error beyond this [rad] counts as divergence
DIVERGENCE_RAD = 10.0


@dataclass
class SimResult:
    """Sampled at every control tick k (t_k = k / rate): measured state, reference, command written.

    ``tau[k]`` is the command applied over [t_k, t_{k+1}). Arrays (N,) or (N, n); a diverged run is
    truncated at the divergence.
    """

    controller: str
    scenario: str
    t: FloatArray
    q: FloatArray
    dq: FloatArray
    q_d: FloatArray
    dq_d: FloatArray
    tau: FloatArray
    diagnostics: dict[str, FloatArray] = field(default_factory=dict)
    diverged: bool = False
    wall_s: float = 0.0

    @property
    def e(self) -> FloatArray:
        return self.q - self.q_d


def simulate(
    scenario: Scenario,
    controller: str | Controller,
    robot: RobotModel | None = None,
    progress: bool = False,
) -> SimResult:
    """Run ``controller`` (a name or an instance) on ``scenario`` in lockstep.

    ``robot`` is the controller's nominal model (default: the shipped robot); the plant is derived from
    it with the scenario's model error.
    """
    robot = robot or load_robot()
    ctl = make_controller(controller, robot) if isinstance(controller, str) else controller
    dt = 1.0 / scenario.rate_hz
    n_cycles = scenario.cycles + 1
    n = robot.n
    joints = SimJointInterface(
        build_plant(scenario, robot), robot.joint_names, period_s=dt, clock="lockstep",
        q0=scenario.q0, dq0=scenario.dq0,
    )
    supervisor = PassThroughSupervisor(robot.torque_peak)
    reference = scenario.reference
    t = np.arange(n_cycles, dtype=np.float64) * dt
    q, dq, q_d, dq_d, tau = (np.full((n_cycles, n), np.nan) for _ in range(5))
    diag: dict[str, FloatArray] = {}
    bar = Progress(scenario.duration, f"{ctl.name}", unit=" s", enabled=progress)
    diverged = False
    k = 0
    wall0 = time.perf_counter()
    with joints:
        joints.configure()
        joints.activate()
        state = joints.read()
        ref = reference.start(state.q, state.dq)
        ctl.reset(state, ref)
        for k in range(n_cycles):
            if k:
                state = joints.read()
                ref = reference.sample(t[k])
            if not np.abs(state.q - ref.q).max() <= DIVERGENCE_RAD:  # a NaN or an inf in q fails it too
                diverged = True
                break
            cmd = supervisor.limit(ctl.update(t[k], state, ref, dt))
            if cmd.brake:  # the pass-through supervisor's answer to a non-finite torque: torque off
                diverged = True
                break
            joints.write(cmd)
            q[k], dq[k], q_d[k], dq_d[k], tau[k] = state.q, state.dq, ref.q, ref.dq, cmd.values
            for key, value in ctl.diagnostics().items():
                if key not in diag:
                    diag[key] = np.full((n_cycles, np.size(value)), np.nan)
                diag[key][k] = value
            if progress and k % 500 == 0:
                bar.update(t[k])
        else:
            k = n_cycles
    wall = time.perf_counter() - wall0
    bar.close("(diverged)" if diverged else f"({scenario.duration / wall:.0f}× real time)")
    sl = slice(0, k)
    return SimResult(
        controller=ctl.name, scenario=scenario.name, t=t[sl], q=q[sl], dq=dq[sl], q_d=q_d[sl],
        dq_d=dq_d[sl], tau=tau[sl], diagnostics={key: v[sl] for key, v in diag.items()},
        diverged=diverged, wall_s=wall,
    )
