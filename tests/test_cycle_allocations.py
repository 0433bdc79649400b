"""A research cycle allocates no array of its own, for every row of the comparison and with a disturbance, step
loads, sensor noise and an actuation delay acting. Three counts over N cycles, machine-independent:

- kept numpy buffers: tracemalloc counts the array buffers (numpy's tracemalloc domain) allocated by the cycles
  that are still alive after each one — fresh states, copies kept as outputs, diagnostics — and finds none (a
  cycle replacing its own array would leave one);
- fresh arrays held: the arrays reachable from the loop (controller, plant, joints, supervisor, traces) after
  the cycles are the very objects held before them; this sees arrays of any origin, numba's too;
- compiled allocations: numba's runtime (NRT) counts its allocations; in a cycle they are exactly the one
  meminfo numba makes for each array argument of a compiled call (counted from the calls' signatures), so no
  compiled call allocates an array, an intermediate or a returned one (boxing a returned array also unpickles
  its type on every call).

What the counts cannot see: numpy buffers allocated and freed inside the cycle (Pinocchio's bindings return
a fresh array per call, dropped once read), and Python ints, floats, tuples and lists."""

from __future__ import annotations

import gc
import sys
import tracemalloc
import types
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from numba.core import types as nb_types
from numba.core.registry import CPUDispatcher
from numba.core.runtime import _nrt_python as nrt  # type: ignore[attr-defined]  # numba's C module

from exort.controllers import kernels, make_controller
from exort.loop.control_loop import ControlLoop
from exort.model import load_robot
from exort.research.scenario import load_scenario
from exort.research.simulate import research_joints, research_loop

#: numpy's tracemalloc domain (``NPY_TRACE_DOMAIN``): the data buffers of numpy arrays
NUMPY_DOMAIN = 389047
CYCLES = 20
ROWS = ("smc", "dsmc", "dsmc_exp", "dtsmc_exp", "adtsmc_exp", "asmc_fnn", "pd_gravity", "computed_torque")
#: (scenario, cycles run before counting): paper scenario 2 past its disturbance's onset at 5 s; a sensing member
#: of the family (noise on q and q̇, a two-period actuation delay); a step-load member past its first step (5.139 s)
PAPER_S2 = ("paper_s2", 5_050)
FAMILY = (("rehab_family#v4", 300), ("rehab_family#0", 5_200))
CASES = [(row, *PAPER_S2) for row in ROWS] + [
    (row, scenario, warm) for row in ("smc", "adtsmc_exp", "asmc_fnn", "computed_torque") for scenario, warm in FAMILY
]
#: the project's packages, whose compiled functions a cycle calls
PACKAGES = ("exort", "drivers", "safety", "hal")
#: objects whose referents are code and modules, not the loop's state
_NOT_STATE = (types.ModuleType, type, types.FunctionType, types.BuiltinFunctionType, types.CodeType)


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


def _held_arrays(root: object) -> dict[int, np.ndarray]:
    """The arrays reachable from ``root`` through the objects' referents (not through code or modules), by id."""
    seen: set[int] = set()
    arrays: dict[int, np.ndarray] = {}
    todo = [root]
    while todo:
        obj = todo.pop()
        if id(obj) in seen or isinstance(obj, _NOT_STATE):
            continue
        seen.add(id(obj))
        if isinstance(obj, np.ndarray):
            arrays[id(obj)] = obj
        else:
            todo.extend(gc.get_referents(obj))
    return arrays


def _fresh_held(root: object, cycle: Callable[[], object], cycles: int) -> int:
    """The arrays reachable from ``root`` after ``cycles`` calls of ``cycle`` that were not before (those held
    before stay referenced here, so no new array can take an old one's id)."""
    before = _held_arrays(root)
    for _ in range(cycles):
        cycle()
    return sum(1 for key in _held_arrays(root) if key not in before)


def _array_arguments() -> dict[tuple[str, int, str], int]:
    """Every compiled function of the project's loaded modules (by its code's file, line and name) and its number
    of array arguments."""
    arguments = {}
    for name, module in list(sys.modules.items()):
        if name.split(".")[0] not in PACKAGES:
            continue
        for obj in list(vars(module).values()):
            if issubclass(type(obj), CPUDispatcher) and obj.signatures:
                code = obj.py_func.__code__
                arguments[(code.co_filename, code.co_firstlineno, code.co_name)] = sum(
                    isinstance(arg, nb_types.Array) for sig in obj.nopython_signatures[:1] for arg in sig.args)
    return arguments


@contextmanager
def _nrt_stats() -> Iterator[None]:
    """NRT's allocation statistics on (they are process-wide and off by default)."""
    was_on = nrt.memsys_stats_enabled()
    nrt.memsys_enable_stats()
    try:
        yield
    finally:
        if not was_on:
            nrt.memsys_disable_stats()


def _compiled_allocations(cycle: Callable[[], object], cycles: int) -> tuple[int, int]:
    """(NRT allocations in ``cycles`` calls of ``cycle``, the array arguments of the compiled calls made in them).
    The compiled calls are seen by the profiler, to which numba reports each call of a compiled function."""
    arguments = _array_arguments()
    passed = [0]

    def profile(frame: types.FrameType, event: str, _arg: object) -> None:
        if event == "call":
            code = frame.f_code
            passed[0] += arguments.get((code.co_filename, code.co_firstlineno, code.co_name), 0)

    with _nrt_stats():
        start = nrt.memsys_get_stats_alloc()
        sys.setprofile(profile)
        try:
            for _ in range(cycles):
                cycle()
        finally:
            sys.setprofile(None)
        return nrt.memsys_get_stats_alloc() - start, passed[0]


def _research_loop(controller: str, scenario_name: str = PAPER_S2[0], warm: int = 300) -> ControlLoop:
    scenario, robot = load_scenario(scenario_name), load_robot()
    joints = research_joints(scenario, robot)
    joints.configure()
    joints.activate()
    loop, _, _ = research_loop(joints, make_controller(controller, robot), scenario, robot)
    loop.run(max_cycles=warm)
    return loop


@pytest.mark.parametrize(("controller", "scenario", "warm"), CASES)
def test_a_research_cycle_allocates_no_array_of_its_own(controller: str, scenario: str, warm: int) -> None:
    loop = _research_loop(controller, scenario, warm)

    def cycle() -> None:
        loop.step(1)

    try:
        assert _kept_per_cycle(cycle, CYCLES) == [0] * CYCLES
        assert _fresh_held(loop, cycle, CYCLES) == 0
        allocated, arguments = _compiled_allocations(cycle, CYCLES)
        assert arguments > 0  # the compiled calls are seen
        assert allocated == arguments
    finally:
        loop.joints.shutdown()
        loop.ring.close()


def test_the_counts_see_an_array_a_cycle_keeps_or_compiled_code_allocates() -> None:
    loop = _research_loop("pd_gravity")
    kept: list[np.ndarray] = []
    n = loop.state.q.shape[0]
    x, par = np.zeros(n), np.zeros((kernels.PARAMS, n))

    def keeping() -> None:
        loop.step(1)
        kept.append(loop.state.q.copy())

    def holding() -> None:
        loop.step(1)
        loop.controller.extra = np.zeros(2)  # type: ignore[attr-defined]

    def compiling() -> None:
        loop.step(1)
        kernels.reach(x, x, x, par, False)  # four array arguments and its fresh result

    try:
        assert _kept_per_cycle(keeping, 3) == [1, 2, 3]
        assert _fresh_held(loop, holding, 3) == 1
        allocated, arguments = _compiled_allocations(compiling, 3)
        assert allocated == arguments + 3
    finally:
        loop.joints.shutdown()
        loop.ring.close()
