"""Simulator speed, beside ``pinocchio.aba`` timed in the same run.

Prints one plant sub-step (µs, median; sub-steps per second) and one 1 kHz control period of the plant
(5 sub-steps, × real time). Controller ``update`` times and whole-scenario speeds per controller are in
``bench/bench_controllers.py`` (the paper's rows) and are printed here for the two baselines.
Run: ``.venv/bin/python bench/bench_sim.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import median_us, pinocchio_baseline, row

from drivers.sim_backend.build import make_plant
from exort.controllers import make_controller
from exort.model import load_robot
from exort.research.compare import BASELINES
from exort.research.scenario import load_scenario
from exort.research.simulate import simulate
from hal.types import JointState


def main() -> None:
    robot = load_robot()
    aba, _ = pinocchio_baseline(robot.model)
    q, v, tau = np.array([0.5, 0.3, 0.2, 1.0, 0.1]), np.full(5, 0.2), np.ones(5)
    plant = make_plant(robot)
    plant.reset(q, v)
    sub = median_us(lambda: plant.step(tau, plant.h), 20000)
    period = median_us(lambda: plant.step(tau, 1e-3), 5000)
    print("plant")
    print(row("one sub-step (5 kHz)", sub, "µs", f"= {sub / aba:.1f}× aba, {1e6 / sub:,.0f} steps/s"))
    print(row("one 1 kHz period (5 sub-steps)", period, "µs", f"= {1e3 / period:.1f}× real time (plant only)"))

    scenario = load_scenario("paper_s1")
    state = JointState.zeros(5)
    state.q[:], state.dq[:] = q, v
    ref = scenario.reference.sample(0.3)
    print("baselines: update (median) and a whole 20 s paper_s1 run")
    for name in BASELINES:
        ctl = make_controller(name, robot)
        ctl.reset(state, ref)
        upd = median_us(lambda ctl=ctl: ctl.update(0.3, state, ref, 1e-3), 5000)  # type: ignore[misc]
        res = simulate(scenario, name, robot)
        note = f"= {upd / aba:.1f}× aba; 20 s run {res.wall_s:.2f} s = {scenario.duration / res.wall_s:.1f}× real time"
        print(row(f"{name}.update", upd, "µs", note))


if __name__ == "__main__":
    main()
