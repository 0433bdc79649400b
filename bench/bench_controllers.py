"""Speed of the paper's controller family, beside ``pinocchio.computeABADerivatives`` and ``pinocchio.aba``
timed in the same run.

For each row: the median and 90th percentile of ``update`` [µs], each call timed on its own *inside a
real closed-loop run* of paper scenario 2 (so the ELM adapts, u saturates, σ is large — the states the
controller really sees), and the whole 20 s scenario at 1 kHz (plant at 5 kHz) as × real time, for
both paper scenarios. The plant-only cost of one period of the same scenario (median; the plant
replays a computed-torque run's commands open loop) is printed too, because it bounds what any
controller can reach.

Run: ``.venv/bin/python bench/bench_controllers.py [names...]``
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import pinocchio_baseline, row, timed_calls

from exort.controllers import make_controller
from exort.controllers.base import Controller
from exort.model import load_robot
from exort.research.scenario import build_plant, load_scenario
from exort.research.simulate import simulate

ROWS = ("smc", "dsmc", "dsmc_exp", "dtsmc_exp", "adtsmc_exp", "asmc_fnn")
RUNS = 5  # whole 20 s runs per scenario and controller; their median × real time is printed


def timed_updates(ctl: Controller) -> list[int]:
    """Wrap ``ctl.update`` so that every call's duration [ns] is recorded."""
    return timed_calls(ctl, "update")


def main(names: list[str]) -> None:
    robot = load_robot()
    _, derivs = pinocchio_baseline(robot.model)

    s1, s2 = load_scenario("paper_s1"), load_scenario("paper_s2")
    # the plant alone on a real trajectory: the commands of a computed-torque run replayed open loop
    # (a constant torque lets the arm fall through every joint range), each period timed on its own
    commands = simulate(s2, "computed_torque", robot).tau
    plant = build_plant(s2, robot)
    plant.reset(s2.q0, s2.dq0)
    plant.set_brakes(False)
    clock, period, per = time.perf_counter_ns, 1.0 / s2.rate_hz, []
    t0 = time.perf_counter()
    for cmd in commands:
        c0 = clock()
        plant.step(cmd, period)
        per.append(clock() - c0)
    plant_s = time.perf_counter() - t0
    plant_us = statistics.median(per) / 1e3
    print(row("plant only, one period of paper_s2 (median)", plant_us, "µs",
              f"= {1e3 / plant_us:.1f}× real time at best; the 20 s took {plant_s:.2f} s wall"))

    print("controllers: update inside a paper_s2 run (median, p90); whole 20 s runs (× real time)")
    for name in names:
        ctl = make_controller(name, robot)
        samples = timed_updates(ctl)
        r2 = simulate(s2, ctl, robot)
        med = statistics.median(samples) / 1e3
        p90 = float(np.percentile(samples, 90)) / 1e3
        x1, x2 = (statistics.median(sc.duration / simulate(sc, name, robot).wall_s for _ in range(RUNS))
                  for sc in (s1, s2))
        note = (f"p90 {p90:6.1f} µs = {med / derivs:4.1f}× ABA-derivatives; 20 s: s1 {x1:5.1f}×, "
                f"s2 {x2:5.1f}× real time" + (" (s2 diverged)" if r2.diverged else ""))
        print(row(f"{name}.update", med, "µs", note))


if __name__ == "__main__":
    main(sys.argv[1:] or list(ROWS))
