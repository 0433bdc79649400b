"""Batch Monte-Carlo: K sweep samples of one controller, one process per sample against one shared process.

Three ways to run the same K samples (``exort.research.sweep.draw_samples``, the sweep's own draws), timed in
one run, CPU time (this process plus its children) and wall time:

1. one process per sample: ``python -c`` runs ``simulate`` on one sample, K times in a row (each pays the
   interpreter, the imports, numba's cache and the model's URDF);
2. one process, the samples one after another (what each worker of ``exort sweep``'s pool does);
3. one process, the K samples stepping together: K loops (``research_loop``), cycle k of every sample
   before cycle k + 1 of any. The traces must equal (2)'s bit for bit.

Then the bound on batching the numerics across samples (numpy over a (K, n) state): Pinocchio takes one
model per call and every sample perturbs the model, so each sample's plant sub-steps (5 ABA) and the law's
computeABADerivatives + CRBA stay one call per sample. Their median cost, timed alone at a state of the
run, is the floor of a sample's cycle; (2)'s cycle ÷ that floor is the most any batching of the rest (the
loop, the law's compiled kernels, the traces) could gain, even at no cost per sample.

Run: ``.venv/bin/python bench/bench_batch.py [--samples 6] [--scenario paper_s2] [--controller adtsmc_exp]``
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import median_us

from exort.controllers import make_controller
from exort.model import load_robot
from exort.research.scenario import Scenario, build_plant, load_scenario
from exort.research.simulate import SimResult, research_joints, research_loop, simulate
from exort.research.sweep import draw_samples

ONE_SAMPLE = """import sys
from exort.research.scenario import load_scenario
from exort.research.simulate import simulate
from exort.research.sweep import draw_samples
scenario, controller, index, count = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
simulate(draw_samples(count, 0)[index].apply(load_scenario(scenario)), controller)
"""


def cpu_s() -> float:
    """CPU time of this process and its waited-for children [s]."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def per_process(scenario: str, controller: str, count: int) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for i in range(count):
        subprocess.run([sys.executable, "-c", ONE_SAMPLE, scenario, controller, str(i), str(count)], check=True,
                       env=env, cwd=ROOT)


def together(scenarios: list[Scenario], controller: str) -> list[np.ndarray]:
    """The samples' loops stepped cycle by cycle in turn; each sample's q trace."""
    robot = load_robot()
    runs = []
    for sc in scenarios:
        joints = research_joints(sc, robot)
        joints.configure()
        joints.activate()
        runs.append((joints, *research_loop(joints, make_controller(controller, robot), sc, robot)))
    steps = [loop.step for _, loop, _, _ in runs]
    for _ in range(runs[0][2].cycles):
        for step in steps:
            step(1)
    out = []
    for joints, loop, traces, _ in runs:
        joints.shutdown()
        loop.ring.close()
        out.append(traces.result(controller, "", False, 0.0).q)
    return out


def pinocchio_floor_us(scenario: Scenario) -> float:
    """Median cost of one sample's Pinocchio calls in one research cycle [µs]: the plant's 5 ABA sub-steps
    and the dynamic law's computeABADerivatives and CRBA, at a state of the scenario."""
    robot = load_robot()
    plant = build_plant(scenario, robot)
    model, data = plant.model, plant.data
    q, dq, tau = scenario.q0 + 0.1, np.full(robot.n, 0.2), np.ones(robot.n)
    law_model, law_data = robot.model, robot.model.createData()

    def calls() -> None:
        for _ in range(5):
            pin.aba(model, data, q, dq, tau)
        pin.computeABADerivatives(law_model, law_data, q, dq, tau)
        pin.crba(law_model, law_data, q)

    return median_us(calls, repeats=3000)


def timed(fn):  # type: ignore[no-untyped-def]
    c0, w0 = cpu_s(), time.perf_counter()
    out = fn()
    return out, cpu_s() - c0, time.perf_counter() - w0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=6)
    ap.add_argument("--scenario", default="paper_s2")
    ap.add_argument("--controller", default="adtsmc_exp")
    args = ap.parse_args()
    base = load_scenario(args.scenario)
    scenarios = [s.apply(base) for s in draw_samples(args.samples, 0)]
    simulate(scenarios[0], args.controller)  # warm: numba's cache, the imports

    _, cpu_proc, wall_proc = timed(lambda: per_process(args.scenario, args.controller, args.samples))
    serial: list[SimResult]
    serial, cpu_serial, wall_serial = timed(lambda: [simulate(sc, args.controller) for sc in scenarios])
    stepped, cpu_together, wall_together = timed(lambda: together(scenarios, args.controller))
    same = all(np.array_equal(a.q, b, equal_nan=True) for a, b in zip(serial, stepped, strict=True))

    cycles = args.samples * (base.cycles + 1)
    print(f"{args.samples} samples of {args.controller} on {args.scenario} ({base.cycles + 1} cycles each), "
          f"CPU s / wall s:")
    print(f"  1. one process per sample       {cpu_proc:7.2f} / {wall_proc:7.2f}")
    print(f"  2. one process, one after another {cpu_serial:5.2f} / {wall_serial:7.2f}   "
          f"({cpu_proc / cpu_serial:.2f}× less CPU than 1)")
    print(f"  3. one process, stepping together {cpu_together:5.2f} / {wall_together:7.2f}   "
          f"(traces equal to 2: {same})")
    per_cycle = cpu_serial / cycles * 1e6
    floor = pinocchio_floor_us(scenarios[0])
    print(f"  a cycle in 2: {per_cycle:.1f} µs of CPU; its Pinocchio calls alone (5 ABA, computeABADerivatives, "
          f"CRBA): {floor:.1f} µs → batching the rest across samples gains at most {per_cycle / floor:.2f}×")


if __name__ == "__main__":
    main()
