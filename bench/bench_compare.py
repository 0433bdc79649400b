"""``exort compare``'s rows in parallel against one after another, measured in one run.

Times ``run_comparison`` of the eight default rows (the paper's six and the two baselines) on scenario 1,
cut to ``--duration`` seconds, ``--repeats`` times each way, alternating: sequential (one process, as
before) and on local processes (``--workers``, default all cores). Prints the medians [s] and their ratio
(target: at most 0.6 on 2 cores), the cores each way used (CPU time / wall: under 1 for sequential means
other work on the machine had the cores) and the load average, and checks that both ways give the same
table.
Run: ``.venv/bin/python bench/bench_compare.py [--duration 5] [--repeats 3] [--workers N]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _timing import row

from exort.model import load_robot
from exort.research.compare import default_controllers, run_comparison
from exort.research.executors import ExecutorSpec
from exort.research.scenario import load_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="scenario length [s] (default 5)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs each way (default 3)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: cores)")
    args = ap.parse_args()
    robot = load_robot()
    scenario = load_scenario("paper_s1").replace(duration=args.duration)
    names = default_controllers()
    ways = {"sequential": ExecutorSpec("local", 1),
            f"{args.workers} local processes": ExecutorSpec("local", args.workers)}
    times: dict[str, list[float]] = {way: [] for way in ways}
    cores: dict[str, list[float]] = {way: [] for way in ways}
    tables: dict[str, str] = {}
    for _ in range(args.repeats):
        for way, spec in ways.items():
            c0, t0 = _cpu_s(), time.perf_counter()
            cmp = run_comparison(scenario, names, robot, progress=False, executor=spec)
            times[way].append(time.perf_counter() - t0)
            cores[way].append((_cpu_s() - c0) / times[way][-1])
            tables[way] = cmp.markdown()
    seq, par = (statistics.median(times[way]) for way in ways)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"compare: {len(names)} rows of {args.duration:g} s, {args.repeats} runs each way, {os.cpu_count()} cores "
          f"(load average after: {load})")
    for way in ways:
        print(row(f"{way} (median)", statistics.median(times[way]), "s",
                  "runs: " + ", ".join(f"{t:.2f}" for t in times[way])
                  + f"; cores used {statistics.median(cores[way]):.2f}"))
    print(row("parallel / sequential", par / seq, "", "target ≤ 0.6"))
    same = len(set(tables.values())) == 1
    print(f"  the same table both ways: {'yes' if same else 'NO'}")
    if not same:
        sys.exit(1)


def _cpu_s() -> float:
    """CPU time of this process and its finished children (the pool's workers) [s]."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


if __name__ == "__main__":
    main()
