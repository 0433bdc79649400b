"""Lockstep research simulation: one controller, one scenario, on the control loop without monitors.

``simulate`` runs ``exort.loop.control_loop.ControlLoop`` in lockstep with the pass-through supervisor
(actuator peak-torque clamp only; ``exort.research.guard.ResearchGuard``, its running path compiled),
because the paper's scenarios leave the human range of motion on purpose; therapy sessions run the same
loop with the ``SafetySupervisor``. The per-cycle traces come from the loop's ``CycleSampler``
(``_Traces``): the columns the indices and figures use, every cycle, straight into one preallocated table,
in place of the telemetry ring. A run ends early, marked ``diverged``, when the state stops being finite,
any joint error exceeds ``DIVERGENCE_RAD``, or the law returns a non-finite torque; the cycle that shows it
is not in the traces (the supervisor writes torque off there). Units: s, rad, rad/s, N·m.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from drivers.sim_backend.driver import SimJointInterface
from exort.controllers import make_controller
from exort.controllers.base import Controller
from exort.loop.control_loop import ControlLoop
from exort.loop.scheduler import Scheduler, SchedulerConfig
from exort.model import RobotModel, load_robot
from exort.research.guard import ResearchGuard
from exort.research.scenario import Scenario, build_plant
from exort.trajectory.reference import Reference
from hal.types import FloatArray, JointState

#: a joint error beyond this [rad] counts as divergence
DIVERGENCE_RAD = 10.0
#: cycles between two updates of the progress bar
PROGRESS_CYCLES = 1000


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
    """The loop's ``CycleSampler`` for a research run: per cycle t, q, q̇, q_d, q̇_d, the written τ and the
    controller's diagnostics, copied into one preallocated table (``cycles`` rows), and nothing else (the
    ring stays empty). Real-time safe: one ``concatenate`` into the row in place per cycle; a cycle out of
    CONTROL, or diagnostics with other keys than at start, fill the diagnostics columns per key (NaN if
    missing)."""

    def __init__(self, n: int, cycles: int) -> None:
        self.n, self.cycles = n, cycles
        self.keys: tuple[str, ...] = ()
        self.diag_cols: dict[str, NDArray[np.intp]] = {}
        self.table = np.empty((0, 0))
        self.rows = 0

    def start(self, diagnostics: dict[str, FloatArray]) -> None:
        n = self.n
        self.keys = tuple(diagnostics)
        widths = [int(np.size(v)) for v in diagnostics.values()]
        self.diag_cols = dict(zip(self.keys, np.split(np.arange(sum(widths)) + 1 + 5 * n, np.cumsum(widths)[:-1]),
                                  strict=True))
        self.table = np.full((self.cycles, 1 + 5 * n + sum(widths)), np.nan)

    def sample(self, cycle: int, t: float, state: JointState, ref: Reference, written: FloatArray,
               diagnostics: dict[str, FloatArray] | None) -> None:
        row = self.table[self.rows]
        row[0] = t
        block = (state.q, state.dq, ref.q, ref.dq, written)
        if diagnostics is not None and tuple(diagnostics) == self.keys:
            np.concatenate((*block, *diagnostics.values()), out=row[1:], casting="unsafe")
        else:
            np.concatenate(block, out=row[1: 1 + 5 * self.n])
            for key, columns in self.diag_cols.items():
                value = None if diagnostics is None else diagnostics.get(key)
                row[columns] = value if value is not None else np.nan
        self.rows += 1

    def result(self, controller: str, scenario: str, diverged: bool, wall_s: float) -> SimResult:
        """The traces up to the divergence (the diverged cycle's row is the last one and is left out)."""
        rows = self.table[: self.rows - 1 if diverged else self.rows]
        n = self.n

        def block(i: int) -> FloatArray:
            return np.ascontiguousarray(rows[:, 1 + i * n: 1 + (i + 1) * n])

        diag = {k: np.ascontiguousarray(rows[:, c] if c.size > 1 else rows[:, c[0]]) for k, c in self.diag_cols.items()}
        return SimResult(controller, scenario, rows[:, 0].copy(), block(0), block(1), block(2), block(3), block(4),
                         diag, diverged, wall_s)


def simulate(
    scenario: Scenario,
    controller: str | Controller,
    robot: RobotModel | None = None,
    on_progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Run ``controller`` (a name or an instance) on ``scenario`` in lockstep; ``on_progress(t)`` with the
    simulated time done [s] every ``PROGRESS_CYCLES`` cycles (e.g. a progress bar, ``exort.progress``).

    ``robot`` is the controller's nominal model (default: the shipped robot); the plant is derived from
    it with the scenario's model error. A controller that raises ends the run, and its exception is raised
    here once the joints are shut down.
    """
    robot = robot or load_robot()
    ctl = make_controller(controller, robot) if isinstance(controller, str) else controller
    wall0 = time.perf_counter()
    joints = research_joints(scenario, robot)
    with joints:
        joints.configure()
        joints.activate()  # before the loop reads its first state: activate() releases the initial velocity
        loop, traces, supervisor = research_loop(joints, ctl, scenario, robot)
        report = (lambda lp: on_progress(lp.t)) if on_progress is not None else None
        loop.run(max_cycles=traces.cycles, on_cycle=report, every=PROGRESS_CYCLES)
        loop.ring.close()  # its segment's name goes now, not when collected: a pool may end this worker first
    wall = time.perf_counter() - wall0
    if supervisor.failure is not None:
        raise supervisor.failure
    return traces.result(ctl.name, scenario.name, bool(supervisor.diverged), wall)


def research_joints(scenario: Scenario, robot: RobotModel) -> SimJointInterface:
    """The scenario's simulated joints (lockstep), with its plant derived from ``robot``; not configured."""
    return SimJointInterface(
        build_plant(scenario, robot), robot.joint_names, period_s=1.0 / scenario.rate_hz, clock="lockstep",
        q0=scenario.q0, dq0=scenario.dq0,
    )


def research_loop(joints: SimJointInterface, ctl: Controller, scenario: Scenario,
                  robot: RobotModel) -> tuple[ControlLoop, _Traces, ResearchGuard]:
    """``simulate``'s loop on ``joints`` (active), with its traces (``scenario.cycles + 1`` rows) and guard."""
    supervisor = ResearchGuard(robot.torque_peak, DIVERGENCE_RAD)
    traces = _Traces(robot.n, scenario.cycles + 1)
    loop = ControlLoop(joints, ctl, scenario.reference, supervisor, robot,
                       Scheduler(SchedulerConfig(scenario.rate_hz, "lockstep", busy_wait_s=0.0)),
                       ring_capacity=1, sampler=traces)
    return loop, traces, supervisor
