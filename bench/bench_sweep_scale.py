"""A Monte-Carlo sweep on 2 worker processes against 1: issue 21's "≥ 1.8× faster on 2 cores".

Runs ``exort sweep SCENARIO --controllers ROWS --samples N --workers W --quiet`` as a child process,
alternating W = 1 and W = 2 for ``--rounds`` rounds, each into a fresh folder. Per run it prints the wall
time, the CPU time of the child and its workers (``RUSAGE_CHILDREN``), the cores that run actually got
(CPU / wall) and the load average before it; then each W's median wall time and the ratio
median(W = 1) / median(W = 2). The sweep's serial work (imports, the pool's start, the output files) is
part of both (about 1.4 s), so a short sweep stays under 2× even on idle cores: 12 samples of two rows
(24 runs) reach about 1.80×, 24 samples about 1.9×; ``--samples`` sets how long it is.
The two ways must write the same table (the sweep is deterministic for its seed): the script fails if not.

Read the ratio with the cores used: on a shared machine a W = 2 run that got 1.2 cores measures the other
work, not the sweep.

Run: ``.venv/bin/python bench/bench_sweep_scale.py [--samples 24] [--rounds 2] [--scenario paper_s2]
[--controllers adtsmc_exp,pd_gravity]``. About rounds × 1.5 × the one-worker sweep's wall time.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = 1.8


def run_sweep(args: argparse.Namespace, workers: int, out: Path) -> tuple[float, float, str]:
    """One sweep as a child process: its wall time [s], its CPU time with its workers' [s] and its table."""
    cmd = [sys.executable, "-m", "exort", "sweep", args.scenario, "--controllers", args.controllers,
           "--samples", str(args.samples), "--seed", "0", "--workers", str(workers), "--quiet", "--out", str(out)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(cmd[1:])}: exit {done.returncode}: {done.stderr.strip().splitlines()[-1:]}")
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, (out / "table.md").read_text()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper_s2")
    ap.add_argument("--controllers", default="adtsmc_exp,pd_gravity")
    ap.add_argument("--samples", type=int, default=24)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    walls: dict[int, list[float]] = {1: [], 2: []}
    tables: dict[int, str] = {}
    print(f"exort sweep {args.scenario} --controllers {args.controllers} --samples {args.samples}, "
          f"{os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for w in (1, 2):
                load = os.getloadavg()[0]
                wall, cpu, tables[w] = run_sweep(args, w, Path(tmp) / f"r{r}w{w}")
                walls[w].append(wall)
                print(f"  round {r + 1}, {w} worker(s): {wall:6.2f} s wall, {cpu:6.2f} s CPU, "
                      f"{cpu / wall:4.2f} cores used (load average {load:.2f} before)")
    if tables[1] != tables[2]:
        sys.exit("the two ways wrote different tables: the sweep is not deterministic for its seed")
    one, two = statistics.median(walls[1]), statistics.median(walls[2])
    verdict = "within" if one / two >= TARGET else "UNDER"
    print(f"  median wall: 1 worker {one:.2f} s, 2 workers {two:.2f} s; speed-up {one / two:.2f}× "
          f"({verdict} the ≥ {TARGET}× target); tables identical")


if __name__ == "__main__":
    main()
