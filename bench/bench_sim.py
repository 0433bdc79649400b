"""Simulator and controller speed, each beside ``pinocchio.aba`` timed in the same run.

Prints: one plant sub-step (µs, median) and sub-steps per second; one 1 kHz control period of the plant
(5 sub-steps); a whole 20 s paper scenario per controller (× real time); each controller's ``update``
(median µs). Run: ``.venv/bin/python bench/bench_sim.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).parent))
from _timing import median_us, row

from exort.compare import default_controllers
from exort.controllers import make_controller
from exort.model import load_robot
from exort.plant import make_plant
from exort.scenario import load_scenario
from exort.simulate import simulate
from hal.types import JointState


def main() -> None:
    robot = load_robot()
    q = np.array([0.5, 0.3, 0.2, 1.0, 0.1])
    v = np.full(5, 0.2)
    tau = np.ones(5)
    data = robot.model.createData()
    aba = median_us(lambda: pin.aba(robot.model, data, q, v, tau), 20000)
    derivs = median_us(lambda: pin.computeABADerivatives(robot.model, data, q, v, tau), 20000)
    plant = make_plant(robot)
    plant.reset(q, v)
    sub = median_us(lambda: plant.step(tau, plant.h), 20000)
    period = median_us(lambda: plant.step(tau, 1e-3), 5000)
    print("baseline (same run)")
    print(row("pinocchio.aba", aba, "µs"))
    print(row("pinocchio.computeABADerivatives", derivs, "µs"))
    print("plant")
    print(row("one sub-step (5 kHz)", sub, "µs", f"= {sub / aba:.1f}× aba, {1e6 / sub:,.0f} steps/s"))
    print(row("one 1 kHz period (5 sub-steps)", period, "µs", f"= {1e3 / period:.1f}× real time (plant only)"))

    scenario = load_scenario("paper_s1")
    state = JointState.zeros(5)
    state.q[:] = q
    state.dq[:] = v
    ref = scenario.reference.sample(0.3)
    print("controllers: update (median) and a whole 20 s paper_s1 run")
    for name in default_controllers():
        ctl = make_controller(name, robot)
        ctl.reset(state, ref)
        k = [0]

        def step(ctl=ctl, k=k) -> None:  # type: ignore[no-untyped-def]
            k[0] += 1
            ctl.update(k[0] * 1e-3, state, ref, 1e-3)

        upd = median_us(step, 5000)
        res = simulate(scenario, name, robot)
        note = f"= {upd / aba:.1f}× aba; 20 s run {res.wall_s:.2f} s = {scenario.duration / res.wall_s:.1f}× real time"
        print(row(f"{name}.update", upd, "µs", note + (" (diverged)" if res.diverged else "")))


if __name__ == "__main__":
    main()
