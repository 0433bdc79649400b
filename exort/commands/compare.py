"""``exort compare SCENARIO [--controllers a,b,...] [--bandwidth HZ | --protocol paper] [--out DIR] [--json FILE]
[--traces DIR] [--workers W] [--executor local|dask|ray] [--cluster ADDRESS]``: the table and figures in
``--out`` (default ``out/<scenario>``; ``exort simulate`` writes elsewhere, so neither overwrites the
other's figures).

The rows run in parallel: on ``--workers`` local processes (default: all cores), or on a Dask or Ray
cluster (``exort.research.executors``, docs/distributed.md); the table is the same wherever they ran.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from exort.commands.preflight import add_executor_options, executor_of
from exort.progress import add_arguments as add_progress_arguments
from exort.research.executors import ExecutorSpec


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML (path or name in configs/scenarios)")
    p.add_argument("--controllers", default=None,
                   help="comma-separated controller names or YAML paths (default: the paper's six rows "
                        "and the two baselines)")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for table.md, table.csv and the PNG figures (default: out/<scenario>)")
    p.add_argument("--json", type=Path, default=None, help="write the summary JSON here")
    p.add_argument("--traces", type=Path, default=None,
                   help="write each row's time series as DIR/<scenario>/<controller>.parquet (docs/reproduction.md)")
    design = p.add_mutually_exclusive_group()
    design.add_argument("--bandwidth", type=float, default=None, metavar="HZ",
                        help="design every row to this closed-loop bandwidth: each row's surface placed so that "
                             "its ideal motion has the floor F* (default: every row as its config says)")
    design.add_argument("--protocol", choices=("paper",), default=None,
                        help="paper: the paper's printed surfaces and reaching law (configs/controllers/paper)")
    add_executor_options(p, "rows run")
    add_progress_arguments(p)


def compare_folder(scenario: str) -> Path:
    """``exort compare``'s default output folder."""
    return Path("out") / scenario


def execute(scenario_arg: str, controllers: list[str], out: Path | None, json_path: Path | None,
            traces: Path | None = None, bandwidth_hz: float | None = None, protocol: str | None = None,
            executor: ExecutorSpec | None = None, default_out: Callable[[str], Path] = compare_folder) -> int:
    """Run (on ``executor``, default here), print the table, write the outputs into ``out`` (default:
    ``default_out(scenario name)``) and the traces into ``traces``. Shared by ``simulate`` and ``compare``."""
    from exort.commands.preflight import check_output_dir, check_output_file
    from exort.controllers import controller_config_path
    from exort.model import load_robot
    from exort.research.compare import run_comparison, write_outputs, write_traces
    from exort.research.scenario import load_scenario

    check_output_file("--json", json_path, make_parents=True)  # write_outputs creates its folder
    scenario = load_scenario(scenario_arg)
    out_dir = out if out is not None else default_out(scenario.name)
    check_output_dir("--out", out_dir)
    check_output_dir("--traces", traces)
    for c in controllers:
        controller_config_path(c)  # fail fast, before any simulation, on an unknown name
    robot = load_robot()
    cmp = run_comparison(scenario, controllers, robot, bandwidth_hz=bandwidth_hz, protocol=protocol,
                         executor=executor)
    print(f"\n{scenario.name}: {scenario.description}\nProtocol: {cmp.protocol}\n")
    print(cmp.markdown())
    written = write_outputs(cmp, out_dir, json_path)
    written += write_traces(cmp, traces, robot) if traces is not None else []
    for path in written:
        print(f"wrote {path}", file=sys.stderr)
    return 0


def run(args: argparse.Namespace) -> int:
    from exort.commands.preflight import check_number, controller_list
    from exort.research.compare import default_controllers

    names = controller_list("--controllers", args.controllers, default_controllers())
    if args.bandwidth is not None:
        check_number("--bandwidth", args.bandwidth, 1e-3)
    executor = executor_of(args)
    return execute(args.scenario, names, args.out, args.json, args.traces, args.bandwidth, args.protocol, executor)
