"""Accuracy per µs of the plant's integrators (``drivers/sim_backend/plant.py``): closed-loop error against a
fine run, and the cost of one control period, for each integrator and rate.

For each (scenario, controller) case: a reference run with explicit friction at ``--fine`` Hz, then one run
per (integrator, rate) and its max |q − q_fine| [rad] over the run; the same run's commands replayed on that
plant alone give its cost per 1 ms period (median, µs). error × cost [rad·µs] is what a first-order method
keeps whatever its step, so the smaller product is the better integrator per µs.

Run: ``.venv/bin/python bench/bench_integrators.py [--seconds 10] [--fine 40000]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from exort.model import load_robot
from exort.research.scenario import build_plant, load_scenario
from exort.research.simulate import simulate

CASES = (("paper_s1", "pd_gravity"), ("paper_s1", "adtsmc_exp"), ("paper_s2", "adtsmc_exp"))
PLANTS = (("explicit_friction", 5000.0), ("explicit_friction", 10000.0), ("explicit_friction", 2500.0),
          ("implicit_friction", 1000.0), ("implicit_friction", 2000.0), ("implicit_friction", 5000.0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--fine", type=float, default=40000.0, help="the reference run's plant rate [Hz]")
    args = ap.parse_args()
    robot = load_robot()
    print(f"closed-loop max |q − q({args.fine:.0f} Hz explicit)| over {args.seconds:g} s, and the plant's cost")
    for name, controller in CASES:
        scenario = load_scenario(name).replace(duration=args.seconds)
        fine = simulate(scenario.replace(plant_rate_hz=args.fine), controller, robot).q
        for integrator, rate in PLANTS:
            sc = scenario.replace(plant_rate_hz=rate, plant_integrator=integrator)
            run = simulate(sc, controller, robot)
            plant = build_plant(sc, robot)
            plant.reset(sc.q0, sc.dq0)
            plant.set_brakes(False)
            per = []
            for cmd in run.tau:
                t0 = time.perf_counter_ns()
                plant.step(cmd, 1.0 / sc.rate_hz)
                per.append(time.perf_counter_ns() - t0)
            cost = statistics.median(per) / 1e3
            n = min(len(fine), len(run.q))
            err = float(np.abs(run.q[:n] - fine[:n]).max())
            print(f"  {name} {controller:<11} {integrator:<18} {rate:6.0f} Hz: plant {cost:6.2f} µs, "
                  f"error {err:.2e} rad, error × cost {err * cost:.2e} rad·µs"
                  + (" (diverged)" if run.diverged else ""))


if __name__ == "__main__":
    main()
