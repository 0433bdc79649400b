"""A research cycle keeps no numpy array it allocated: over N cycles, tracemalloc counts the array buffers
(numpy's tracemalloc domain) allocated by the cycles that are still alive after each one — fresh states,
copies kept as outputs, diagnostics — and finds none (a cycle replacing its own array would leave one).
A count, not a time: machine-independent.

What tracemalloc cannot see: buffers allocated and freed inside the cycle (Pinocchio's bindings return a
fresh array per call, dropped once read), Python ints and floats, and arrays numba allocates itself."""

from __future__ import annotations

import tracemalloc
from collections.abc import Callable

import numpy as np
import pytest

from exort.controllers import make_controller
from exort.loop.control_loop import ControlLoop
from exort.model import load_robot
from exort.research.scenario import load_scenario
from exort.research.simulate import research_joints, research_loop

#: numpy's tracemalloc domain (``NPY_TRACE_DOMAIN``): the data buffers of numpy arrays
NUMPY_DOMAIN = 389047
CYCLES = 20


def _kept_per_cycle(cycle: Callable[[], object], cycles: int) -> list[int]:
    """After each of ``cycles`` calls of ``cycle``: the numpy buffers allocated by the calls so far (a frame of
    this file in the block's traceback) that are still alive."""
    probe = tracemalloc.Filter(True, __file__, all_frames=True)
    counts = []
    tracemalloc.start(64)
    try:
        for _ in range(cycles):
            cycle()
            traces = tracemalloc.take_snapshot().filter_traces([probe]).traces
            counts.append(sum(1 for t in traces if t.domain == NUMPY_DOMAIN))
    finally:
        tracemalloc.stop()
    return counts


def _research_loop(controller: str) -> ControlLoop:
    scenario, robot = load_scenario("paper_s2"), load_robot()
    joints = research_joints(scenario, robot)
    joints.configure()
    joints.activate()
    loop, _, _ = research_loop(joints, make_controller(controller, robot), scenario, robot)
    loop.run(max_cycles=300)  # past start-up and the disturbance's onset
    return loop


@pytest.mark.parametrize("controller", ["adtsmc_exp", "pd_gravity", "computed_torque"])
def test_a_research_cycle_keeps_no_array_it_allocated(controller: str) -> None:
    loop = _research_loop(controller)

    def cycle() -> None:
        loop.step(1)

    try:
        assert _kept_per_cycle(cycle, CYCLES) == [0] * CYCLES
    finally:
        loop.joints.shutdown()
        loop.ring.close()


def test_the_count_sees_an_array_a_cycle_keeps() -> None:
    loop = _research_loop("pd_gravity")
    kept: list[np.ndarray] = []

    def cycle() -> None:
        loop.step(1)
        kept.append(loop.state.q.copy())

    try:
        assert _kept_per_cycle(cycle, 3) == [1, 2, 3]
    finally:
        loop.joints.shutdown()
        loop.ring.close()
