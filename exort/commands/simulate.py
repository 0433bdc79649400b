"""``exort simulate SCENARIO --controller NAME``: one lockstep run, its indices and figures.

The outputs go to ``--out`` (default ``out/simulate_<scenario>/<controller>``): a folder of its own for each
controller, apart from ``exort compare``'s ``out/<scenario>``, so that neither command overwrites the
other's figures.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from exort.progress import add_arguments as add_progress_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML (path or name in configs/scenarios)")
    p.add_argument("--controller", default="adtsmc_exp", help="controller name or YAML (default: adtsmc_exp)")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for the table and figures (default: out/simulate_<scenario>/<controller>)")
    p.add_argument("--json", type=Path, default=None, help="write the indices as JSON")
    add_progress_arguments(p)


def simulate_folder(scenario: str, controller: str) -> Path:
    """``exort simulate``'s default output folder (a controller given as a YAML path by its file name)."""
    return Path("out") / f"simulate_{scenario}" / Path(controller).stem


def run(args: argparse.Namespace) -> int:
    from exort.commands.compare import execute

    return execute(args.scenario, [args.controller], args.out, args.json,
                   default_out=lambda scenario: simulate_folder(scenario, args.controller))
