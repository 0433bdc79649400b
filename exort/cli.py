"""The ``exort`` command line: one dispatcher, one module per subcommand in ``exort.commands``.

Each command module defines ``add_arguments(parser)`` and ``run(args) -> int`` and imports its heavy
dependencies inside ``run`` so that ``exort --help`` stays fast. Errors that exort raises on purpose
(``HalError``, e.g. a bad config) are printed as one line without a traceback; exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from exort import distribution_version
from exort.progress import mode_of, using_mode
from hal.errors import HalError

#: subcommand -> (module in exort.commands, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("run", "run a therapy session (default: the default session on the simulator, real time)"),
    "simulate": ("simulate", "simulate one controller on a scenario (lockstep)"),
    "compare": ("compare", "compare controllers on a scenario and write the paper's table and figures"),
    "tune": ("tune", "search a controller's gains with an optimiser"),
    "sweep": ("sweep", "Monte-Carlo robustness sweep over model errors"),
    "ctl": ("ctl", "send pause|resume|stop|estop|reset|end|status to a running session"),
    "emulate": ("emulate", "run CiA-402 drive emulators on a CAN bus"),
    "check": ("check", "validate a deploy config and print the CAN bus load"),
    "doctor": ("doctor", "check this machine's real-time readiness"),
    "replay": ("replay", "turn a session record into a Rerun .rrd"),
    "report": ("report", "write a clinician's one-page session report"),
    "export": ("export", "write a session record's per-cycle table as CSV"),
    "runs": ("runs", "list and query the session records under a folder with SQL (DuckDB)"),
}


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser, with every subcommand whose module is present."""
    parser = argparse.ArgumentParser(prog="exort", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"exort {distribution_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in COMMANDS.items():
        try:
            module = importlib.import_module(f"exort.commands.{module_name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"exort.commands.{module_name}":
                raise
            continue
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``exort`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        with using_mode(mode_of(args)):
            return int(args._run(args))
    except HalError as exc:
        print(f"exort {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"exort {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
