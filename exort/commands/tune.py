"""``exort tune SCENARIO... --controller NAME [--out FILE] [--population P] [--generations G]``.

Searches the controller's gains with differential evolution on the given scenarios, validates on a
held-out scenario (``--validate``, default: a perturbed variant of the first scenario, see
``exort.research.tuning.holdout_scenario``) and writes the tuned controller YAML. After each generation the best
gains so far go to ``<out>.best-so-far.yaml`` (removed when the search completes), so that Ctrl-C (exit
status 130) or a crash keeps them.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from exort.commands.preflight import MAX_WORKERS

MAX_POPULATION = 1000  # candidates a generation
MAX_GENERATIONS = 1000


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenarios", nargs="+",
                   help="training scenario YAMLs (paths or names in configs/scenarios); a family name stands for "
                        "its training members, FAMILY#K for one (docs/reproduction.md)")
    p.add_argument("--controller", required=True, help="controller config name or YAML path")
    p.add_argument("--validate", default=None,
                   help="held-out validation scenario, e.g. a family's FAMILY#v0 (default: derived, see docs)")
    p.add_argument("--out", type=Path, default=None, help="tuned YAML (default: out/tune/<controller>.yaml)")
    p.add_argument("--population", type=int, default=12, help="candidates per generation (default 12)")
    p.add_argument("--generations", type=int, default=6, help="generations (default 6)")
    p.add_argument("--seed", type=int, default=0, help="optimiser seed (default 0)")
    p.add_argument("--objective", choices=("mean", "cvar"), default="mean",
                   help="mean: the mean normalised ISE/TV/CE; cvar: the worst 30 %% of issue 16's target margins "
                        "against PD + g, with a TV and saturation budget (exort.research.robust; default mean)")
    p.add_argument("--workers", type=int, default=min(os.cpu_count() or 1, MAX_WORKERS),
                   help="parallel simulations (default: all cores, at most 1024)")


def run(args: argparse.Namespace) -> int:
    from exort.commands.preflight import check_number, check_output_file
    from exort.controllers import controller_config_path
    from exort.research.scenario import load_scenario, load_scenarios
    from exort.research.tuning import tune, write_checkpoint_yaml, write_tuned_yaml

    check_number("--population", args.population, 5, MAX_POPULATION)  # differential evolution needs five
    check_number("--generations", args.generations, 1, MAX_GENERATIONS)
    check_number("--workers", args.workers, 1, MAX_WORKERS)
    source = controller_config_path(args.controller)
    out = args.out or Path("out") / "tune" / f"{source.stem}.yaml"
    check_output_file("--out", out, make_parents=True)  # write_tuned_yaml creates its folder
    scenarios = [sc for arg in args.scenarios for sc in load_scenarios(arg)]
    validation = load_scenario(args.validate) if args.validate else None
    best = out.with_name(f"{out.stem}.best-so-far.yaml")
    try:
        result = tune(
            args.controller, scenarios, validation, population=args.population, generations=args.generations,
            seed=args.seed, workers=args.workers, objective=args.objective,
            report=lambda line: print(line, file=sys.stderr, flush=True),
            checkpoint=lambda params, generation, score: write_checkpoint_yaml(
                source, params, generation, args.generations, score, best),
        )
    except KeyboardInterrupt:
        kept = f"the best gains so far are in {best} (not validated)" if best.exists() else "no generation finished"
        print(f"interrupted: {kept}", file=sys.stderr)
        return 130
    print(f"wrote {write_tuned_yaml(result, source, out)}")
    best.unlink(missing_ok=True)
    return 0
