"""``exort simulate SCENARIO --controller NAME``: one lockstep run, its indices and figures."""

from __future__ import annotations

import argparse
from pathlib import Path

from exort.progress import add_arguments as add_progress_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML (path or name in configs/scenarios)")
    p.add_argument("--controller", default="adtsmc_exp", help="controller name or YAML (default: adtsmc_exp)")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for the table and figures (default: out/<scenario>, shared with exort compare)")
    p.add_argument("--json", type=Path, default=None, help="write the indices as JSON")
    add_progress_arguments(p)


def run(args: argparse.Namespace) -> int:
    from exort.commands.compare import execute

    return execute(args.scenario, [args.controller], args.out, args.json)
