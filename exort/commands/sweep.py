"""``exort sweep SCENARIO [--controllers a,b] [--samples N] [--seed S] [--out DIR] [--workers W] [--resume]
[--executor local|dask|ray] [--cluster ADDRESS]``.

Monte-Carlo robustness sweep (``exort.research.sweep``): prints the per-controller table (median and p95 ISE
and CE, divergence and failure counts) and writes table.md, runs.csv and boxplot.png into ``--out``. Every run is
journalled into ``--out``/runs.jsonl as it finishes; after an interruption (Ctrl-C, exit status 130) or
a crash, the same command with ``--resume`` runs only what is missing. The runs execute on local processes,
or a Dask or Ray cluster (``exort.research.executors``; docs/distributed.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from exort.commands.preflight import add_executor_options, executor_of
from exort.progress import add_arguments as add_progress_arguments
from exort.progress import progress

MAX_SAMPLES = 100_000  # Monte-Carlo samples (each a whole simulation per controller)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML (path or name in configs/scenarios; FAMILY#K for a family member)")
    p.add_argument("--controllers", default=None,
                   help="comma-separated controller names (default: the paper's six rows and the baselines)")
    p.add_argument("--samples", type=int, default=50, help="Monte-Carlo samples (default 50)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sample generator (default 0)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: out/sweep_<scenario>)")
    p.add_argument("--resume", action="store_true",
                   help="continue the interrupted sweep journalled in --out/runs.jsonl (same scenario, "
                        "controllers, samples and seed)")
    add_progress_arguments(p)
    add_executor_options(p, "runs")


def run(args: argparse.Namespace) -> int:
    from exort.commands.preflight import check_number, check_output_dir, controller_list
    from exort.controllers import controller_config_path
    from exort.paths import find_config
    from exort.research.compare import default_controllers
    from exort.research.scenario import load_scenario
    from exort.research.sweep import Journal, draw_samples, markdown, run_sweep, summarise, sweep_header, write_outputs

    check_number("--samples", args.samples, 1, MAX_SAMPLES)
    executor = executor_of(args)
    scenario = load_scenario(args.scenario)
    names = controller_list("--controllers", args.controllers, default_controllers())
    out = args.out or Path("out") / f"sweep_{scenario.name}"
    check_output_dir("--out", out)
    files = [controller_config_path(c) for c in names]
    scenario_file = find_config(args.scenario.rsplit("#", 1)[0], "scenarios", "no such scenario file")
    header = sweep_header(scenario.source, scenario_file, files, names, args.samples, args.seed)
    journal = Journal(out / "runs.jsonl", header)
    done = journal.resume() if args.resume else []
    samples = draw_samples(args.samples, args.seed)
    total = len(samples) * len(names)
    if done:
        print(f"resuming: {len(done)} of {total} runs already in {journal.path}", file=sys.stderr)
    journal.open(done)
    try:
        with progress(total, f"sweep {scenario.name}", unit=" runs") as bar:
            bar.resumed_at(len(done))
            runs = run_sweep(scenario, names, samples, args.workers, lambda n, _total, _elapsed: bar.update_to(n),
                             done=done, on_run=journal.add, executor=executor)
    except KeyboardInterrupt:
        print(f"interrupted: the finished runs are kept in {journal.path}; the same command with --resume "
              "continues", file=sys.stderr)
        return 130
    finally:
        journal.close()
    summaries = summarise(runs, names)
    title = f"{scenario.name}: {args.samples} samples, seed {args.seed}"
    print(markdown(summaries, title))
    for path in write_outputs(runs, summaries, samples, out, title):
        print(f"wrote {path}", file=sys.stderr)
    return 0
