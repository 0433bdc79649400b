"""``exort sweep SCENARIO [--controllers a,b] [--samples N] [--seed S] [--out DIR] [--workers W]``.

Monte-Carlo robustness sweep (``exort.sweep``): prints the per-controller table (median and p95 ISE
and CE, divergence count) and writes table.md, runs.csv and boxplot.png into ``--out``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML (path or name in configs/scenarios)")
    p.add_argument("--controllers", default=None,
                   help="comma-separated controller names (default: the paper's six rows and the baselines)")
    p.add_argument("--samples", type=int, default=50, help="Monte-Carlo samples (default 50)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sample generator (default 0)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: out/sweep_<scenario>)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="parallel runs (default: all cores)")


def run(args: argparse.Namespace) -> int:
    from exort.commands.preflight import check_number, check_output_dir, controller_list
    from exort.compare import default_controllers
    from exort.controllers import controller_config_path
    from exort.progress import Progress
    from exort.scenario import load_scenario
    from exort.sweep import draw_samples, markdown, run_sweep, summarise, write_outputs

    check_number("--samples", args.samples, 1)
    check_number("--workers", args.workers, 1)
    scenario = load_scenario(args.scenario)
    names = controller_list("--controllers", args.controllers, default_controllers())
    out = args.out or Path("out") / f"sweep_{scenario.name}"
    check_output_dir("--out", out)
    for c in names:
        controller_config_path(c)
    samples = draw_samples(args.samples, args.seed)
    bar = Progress(len(samples) * len(names), f"sweep {scenario.name}", unit=" runs")
    runs = run_sweep(scenario, names, samples, args.workers, lambda done, total, _elapsed: bar.update(done))
    bar.close()
    summaries = summarise(runs, names)
    title = f"{scenario.name}: {args.samples} samples, seed {args.seed}"
    print(markdown(summaries, title))
    for path in write_outputs(runs, summaries, samples, out, title):
        print(f"wrote {path}", file=sys.stderr)
    return 0
