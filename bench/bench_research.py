"""Cost of one lockstep research cycle (``exort.research.simulate``) against the physics and the control law
it runs, measured in the same run.

1. ``controller.update`` alone: median of every call timed on its own inside a closed-loop run [µs].
2. The plant alone: the same run's written commands replayed open loop, each control period timed on its
   own, median [µs] (``plant.step``: the scenario's integrator, sub-steps and disturbance).
3. Whole runs (``--runs``, untimed inside): process CPU per cycle [µs] (median over the runs) and × real
   time by wall and by CPU, and the loop's phase medians [µs] of the last run (``CycleStats``; 1 µs bins).
   The per-run set-up (controller, plant, loop: a one-cycle run's CPU, median) is printed apart; the
   cycle includes it, as a sweep pays it.

The three are measured back to back in each of ``--runs`` rounds; the ratio is each round's, and the
median is printed. The target ratio: cycle ≤ 1.5 × (plant + update). CPU time, not wall, is the cycle's cost on a shared
machine (wall time counts the time other processes held the core); both are printed.

Run: ``.venv/bin/python bench/bench_research.py [--scenario paper_s2] [--controller adtsmc_exp] [--runs 5]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_controllers import timed_updates

from exort.controllers import make_controller
from exort.loop.control_loop import ControlLoop
from exort.model import RobotModel, load_robot
from exort.research.scenario import Scenario, build_plant, load_scenario
from exort.research.simulate import simulate
from exort.telemetry.ring import PHASES
from hal.types import FloatArray


def capture_loops() -> list[ControlLoop]:
    """Keep every ``ControlLoop`` that runs from now on (for its cycle statistics after the run)."""
    loops: list[ControlLoop] = []
    inner = ControlLoop.run

    def run(self: ControlLoop, **kwargs: Any) -> str:
        loops.append(self)
        return inner(self, **kwargs)

    ControlLoop.run = run  # type: ignore[method-assign]
    return loops


def plant_period_us(scenario: Scenario, robot: RobotModel, commands: FloatArray) -> float:
    """Median time [µs] of one control period of the scenario's plant, replaying ``commands`` open loop."""
    plant = build_plant(scenario, robot)
    plant.reset(scenario.q0, scenario.dq0)
    plant.set_brakes(False)
    clock, period, per = time.perf_counter_ns, 1.0 / scenario.rate_hz, []
    for cmd in commands:
        c0 = clock()
        plant.step(cmd, period)
        per.append(clock() - c0)
    return statistics.median(per) / 1e3


def one_round(scenario: Scenario, controller: str, robot: RobotModel) -> tuple[float, float, float, float, float]:
    """(update µs, plant µs, cycle µs of CPU, wall s, CPU s): one timed-update run, its commands replayed on
    the plant alone, and one untimed run, back to back."""
    ctl = make_controller(controller, robot)
    samples = timed_updates(ctl)
    commands = simulate(scenario, ctl, robot).tau
    update_us = statistics.median(samples) / 1e3
    plant_us = plant_period_us(scenario, robot, commands)
    c0, w0 = time.process_time(), time.perf_counter()
    r = simulate(scenario, controller, robot)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    return update_us, plant_us, cpu / len(r.t) * 1e6, wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper_s2")
    ap.add_argument("--controller", default="adtsmc_exp")
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    robot, scenario = load_robot(), load_scenario(args.scenario)

    loops = capture_loops()
    rounds = [one_round(scenario, args.controller, robot) for _ in range(args.runs)]
    update_us, plant_us, cycle_us, wall_s, cpu_s = (statistics.median(col) for col in zip(*rounds, strict=True))
    ratios = [c / (p + u) for u, p, c, _, _ in rounds]
    phases = loops[-1].scheduler.stats.summary()["phases_s"]
    setups = []
    for _ in range(args.runs):
        c0 = time.process_time()
        simulate(scenario.replace(duration=1.0 / scenario.rate_hz), args.controller, robot)
        setups.append(time.process_time() - c0)
    setup_us = statistics.median(setups) / (scenario.cycles + 1) * 1e6

    print(f"research cycle, {args.controller} on {args.scenario} "
          f"({scenario.duration:.0f} s at {scenario.rate_hz:.0f} Hz, plant {scenario.plant_rate_hz:.0f} Hz), "
          f"medians of {args.runs} rounds")
    print(f"  {args.controller}.update alone (median in a run)    {update_us:7.2f} µs")
    print(f"  plant.step alone, one period (median)           {plant_us:7.2f} µs")
    print(f"  whole cycle, process CPU per cycle              {cycle_us:7.2f} µs "
          f"(of which the run's set-up {setup_us:.2f} µs)")
    ratio = statistics.median(ratios)
    print(f"  cycle / (plant + update) = {ratio:.2f}, per round {min(ratios):.2f}..{max(ratios):.2f} "
          f"({'within' if ratio <= 1.5 else 'OVER'} the 1.5 target); "
          f"loop overhead {cycle_us - plant_us - update_us:.1f} µs")
    x_wall, x_cpu = scenario.duration / wall_s, scenario.duration / cpu_s
    print(f"  × real time: {x_wall:.1f} by wall, {x_cpu:.1f} by CPU "
          f"({'within' if x_cpu >= 15 else 'OVER'} the ≥ 15× target by CPU)")
    print("  phase medians of the last run: " + ", ".join(f"{p} {phases[p]['p50'] * 1e6:.0f}" for p in PHASES)
          + " µs (1 µs bins)")


if __name__ == "__main__":
    main()
