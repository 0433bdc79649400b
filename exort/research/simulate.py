"""Lockstep research simulation: one controller, one scenario, on the control loop without monitors.

``simulate`` runs ``exort.loop.control_loop.ControlLoop`` in lockstep with the ``PassThroughSupervisor``
(actuator peak-torque clamp only), because the paper's scenarios leave the human range of motion on
purpose; therapy sessions run the same loop with the ``SafetySupervisor``. The per-cycle traces come from
the loop's telemetry ring, drained every ``DRAIN_CYCLES`` cycles (outside the timed cycle). A run ends
early, marked ``diverged``, when the state stops being finite, any joint error exceeds ``DIVERGENCE_RAD``,
or the law returns a non-finite torque; the cycle that shows it is not in the traces (the pass-through
supervisor writes torque off there). Units: s, rad, rad/s, N·m.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from drivers.sim_backend.driver import SimJointInterface
from exort.controllers import make_controller
from exort.controllers.base import Controller
from exort.loop.control_loop import ControlLoop
from exort.loop.scheduler import Scheduler, SchedulerConfig
from exort.model import RobotModel, load_robot
from exort.research.progress import Progress
from exort.research.scenario import Scenario, build_plant
from hal.types import FloatArray
from safety.pass_through import PassThroughSupervisor

#: a joint error beyond this [rad] counts as divergence
DIVERGENCE_RAD = 10.0
#: cycles between two drains of the loop's ring into the traces (the ring holds twice as many)
DRAIN_CYCLES = 1000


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


class _Traces:
    """The loop's telemetry rows of a whole run, drained from its ring into one preallocated table."""

    def __init__(self, loop: ControlLoop, cycles: int, bar: Progress | None) -> None:
        self.layout = loop.layout
        self.reader = loop.ring.reader("simulate")
        self.table = np.empty((cycles, loop.layout.width))
        self.rows = 0
        self.bar = bar

    def drain(self, loop: ControlLoop) -> None:
        rows, dropped = self.reader.drain()
        if dropped:
            raise RuntimeError(f"simulate lost {dropped} telemetry rows (the ring is too small for DRAIN_CYCLES)")
        self.table[self.rows: self.rows + len(rows)] = rows
        self.rows += len(rows)
        if self.bar is not None:
            self.bar.update(loop.t)

    def result(self, controller: str, scenario: str, diverged: bool, wall_s: float) -> SimResult:
        """The traces up to the divergence (the diverged cycle's row is the last one and is left out)."""
        rows = self.table[: self.rows - 1 if diverged else self.rows]
        lay = self.layout

        def col(name: str) -> FloatArray:
            return np.ascontiguousarray(lay.view(rows, name))

        diag = {name[5:]: col(name) for name in lay.channels if name.startswith("diag.")}
        return SimResult(controller, scenario, col("t")[:, 0].copy(), col("q"), col("dq"), col("q_d"), col("dq_d"),
                         col("tau"), diag, diverged, wall_s)


def simulate(
    scenario: Scenario,
    controller: str | Controller,
    robot: RobotModel | None = None,
    progress: bool = False,
) -> SimResult:
    """Run ``controller`` (a name or an instance) on ``scenario`` in lockstep.

    ``robot`` is the controller's nominal model (default: the shipped robot); the plant is derived from
    it with the scenario's model error. A controller that raises ends the run, and its exception is raised
    here once the joints are shut down.
    """
    robot = robot or load_robot()
    ctl = make_controller(controller, robot) if isinstance(controller, str) else controller
    cycles = scenario.cycles + 1
    joints = SimJointInterface(
        build_plant(scenario, robot), robot.joint_names, period_s=1.0 / scenario.rate_hz, clock="lockstep",
        q0=scenario.q0, dq0=scenario.dq0,
    )
    supervisor = PassThroughSupervisor(robot.torque_peak, divergence_rad=DIVERGENCE_RAD)
    bar = Progress(scenario.duration, f"{ctl.name}", unit=" s", enabled=progress)
    wall0 = time.perf_counter()
    with joints:
        joints.configure()
        joints.activate()  # before the loop reads its first state: activate() releases the initial velocity
        loop = ControlLoop(joints, ctl, scenario.reference, supervisor, robot,
                           Scheduler(SchedulerConfig(scenario.rate_hz, "lockstep", busy_wait_s=0.0)),
                           ring_capacity=2 * DRAIN_CYCLES)
        traces = _Traces(loop, cycles, bar if progress else None)
        loop.run(max_cycles=cycles, on_cycle=traces.drain, every=DRAIN_CYCLES)
        traces.drain(loop)
        loop.ring.close()  # its segment's name goes now, not when collected: a pool may end this worker first
    wall = time.perf_counter() - wall0
    if supervisor.failure is not None:
        raise supervisor.failure
    diverged = bool(supervisor.diverged)
    bar.close("(diverged)" if diverged else f"({scenario.duration / wall:.0f}× real time)")
    return traces.result(ctl.name, scenario.name, diverged, wall)
