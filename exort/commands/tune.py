"""``exort tune SCENARIO... --controller NAME [--out FILE] [--population P] [--generations G] [--sampler S]
[--storage URL] [--study NAME] [--resume | --join] [--executor local|dask|ray]``.

Searches the controller's gains in an Optuna study (``exort.research.study``: CMA-ES, TPE or DE, pruning),
validates on a held-out scenario (``--validate``, default: a perturbed variant of the first scenario, see
``exort.research.tuning.holdout_scenario``) and writes the tuned controller YAML. Every trial is stored as
it ends, in SQLite beside ``--out`` (``<out>.db``) or in ``--storage`` (e.g. PostgreSQL for many hosts):
after Ctrl-C (exit status 130, the best gains so far also in ``<out>.best-so-far.yaml``) or a crash, the
same command with ``--resume`` continues, and ends with the same best trial as a run never stopped.
``--join`` adds this process as a worker of a study on a shared server. Progress: a bar with the best J
so far and an ETA, and a line per trial. docs/tuning.md has the dashboard and the many-host set-up.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from exort.commands.preflight import add_executor_options, executor_of
from exort.progress import add_arguments as add_progress_arguments
from exort.progress import progress

if TYPE_CHECKING:
    from exort.research.tuning import StudySpec

MAX_POPULATION = 1000  # trials a generation
MAX_GENERATIONS = 1000


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenarios", nargs="+",
                   help="training scenario YAMLs (paths or names in configs/scenarios); a family name stands for "
                        "its training members, FAMILY#K for one (docs/reproduction.md)")
    p.add_argument("--controller", required=True, help="controller config name or YAML path")
    p.add_argument("--validate", default=None,
                   help="held-out validation scenario, e.g. a family's FAMILY#v0 (default: derived, see docs)")
    p.add_argument("--out", type=Path, default=None, help="tuned YAML (default: out/tune/<controller>.yaml)")
    p.add_argument("--population", type=int, default=12, help="trials per generation (default 12)")
    p.add_argument("--generations", type=int, default=6, help="generations after the initial gains (default 6)")
    p.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    p.add_argument("--sampler", choices=("cmaes", "tpe", "de"), default="cmaes",
                   help="Optuna's CMA-ES (default), TPE, or differential evolution (docs/tuning.md)")
    p.add_argument("--storage", default=None, metavar="URL",
                   help="the study's database: sqlite:///FILE or postgresql://USER@HOST/DB (default: <out>.db)")
    p.add_argument("--study", default=None, help="study name (default: the controller's)")
    p.add_argument("--objective", choices=("mean", "cvar"), default="mean",
                   help="mean: the mean normalised ISE/TV/CE; cvar: the worst 30 %% of issue 16's target margins "
                        "against PD + g, with a TV and saturation budget (exort.research.robust; default mean)")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true",
                       help="continue the study after Ctrl-C or a crash, running the trials left unfinished")
    again.add_argument("--join", action="store_true",
                       help="work on the study beside other running workers (created if missing)")
    add_executor_options(p, "simulations")
    add_progress_arguments(p)


def run(args: argparse.Namespace) -> int:
    from exort.commands.preflight import check_number, check_output_file
    from exort.controllers import controller_config_path
    from exort.research.scenario import load_scenario, load_scenarios
    from exort.research.study import generation_end, open_storage, storage_url
    from exort.research.tuning import StudySpec, tune, write_tuned_yaml

    check_number("--population", args.population, 5, MAX_POPULATION)
    check_number("--generations", args.generations, 1, MAX_GENERATIONS)
    source = controller_config_path(args.controller)
    out = args.out or Path("out") / "tune" / f"{source.stem}.yaml"
    check_output_file("--out", out, make_parents=True)  # write_tuned_yaml creates its folder
    scenarios = [sc for arg in args.scenarios for sc in load_scenarios(arg)]
    validation = load_scenario(args.validate) if args.validate else None
    study = StudySpec(storage_url(args.storage, out.with_suffix(".db")), args.study, args.resume, args.join,
                      executor_of(args))
    if study.storage is not None:  # a database that cannot be opened fails here, before any simulation
        open_storage(study.storage)
    try:
        budget = generation_end(args.generations, args.population)
        with progress(budget, f"tune {source.stem}", unit=" trials") as bar:
            first: list[int] = []  # the first count seen: trials of earlier runs of the study (resumed)

            def on_trial(finished: int, _budget: int, best: float | None) -> None:
                if not first:
                    first.append(finished)
                    bar.resumed_at(finished)
                bar.update_to(finished)
                bar.note("" if best is None else f"best J {best:.4f}")

            result = tune(args.controller, scenarios, validation, population=args.population,
                          generations=args.generations, seed=args.seed, sampler=args.sampler, study=study,
                          report=bar.write, on_trial=on_trial, objective=args.objective)
    except KeyboardInterrupt:
        print(f"interrupted: {_keep_best(source, study, out)}; the same command with --resume continues",
              file=sys.stderr)
        return 130
    print(f"wrote {write_tuned_yaml(result, source, out)}")
    out.with_name(f"{out.stem}.best-so-far.yaml").unlink(missing_ok=True)
    return 0


def _keep_best(source: Path, study: StudySpec, out: Path) -> str:
    """After Ctrl-C: the study's best gains so far into ``<out>.best-so-far.yaml``; what was kept, as a phrase."""
    from exort.research.tuning import best_so_far, write_checkpoint_yaml

    found = best_so_far(source, study)
    if found is None:
        return f"no trial finished ({study.storage} keeps the study)"
    params, number, value = found
    best = write_checkpoint_yaml(source, params, number, value, out.with_name(f"{out.stem}.best-so-far.yaml"))
    return f"every finished trial is in {study.storage}, the best gains so far in {best} (not validated)"
