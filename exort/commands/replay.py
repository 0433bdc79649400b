"""``exort replay SESSION_DIR``: the session record as a Rerun .rrd with the default blueprint.

``exort replay FILE.rrd``: what Rerun can read of a torn .rrd (a killed writer's), as a new file
(``exort.telemetry.rrd_salvage``; default ``FILE.replay.rrd``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from exort.progress import add_arguments as add_progress_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("session", type=Path, help="the session folder (written by exort run), or an .rrd to salvage")
    p.add_argument("-o", "--out", type=Path, default=None, help="output .rrd (default: SESSION_DIR/replay.rrd)")
    p.add_argument("--no-3d", action="store_true", help="leave out the 3D arms (smaller file)")
    add_progress_arguments(p)


def run(args: argparse.Namespace) -> int:
    from exort.commands.preflight import check_output_file
    from exort.records.replay import replay
    from hal.errors import ConfigError

    if args.out is not None and args.out.suffix != ".rrd":
        raise ConfigError(f"--out {args.out}: the file name must end in .rrd")
    check_output_file("--out", args.out)
    if args.session.suffix == ".rrd" and args.session.is_file():
        return _salvage(args.session, args.out or args.session.with_suffix(".replay.rrd"))
    path = replay(args.session, args.out, with_robot=not args.no_3d)
    print(f"wrote {path} (open it with: rerun {path})")
    return 0


def _salvage(source: Path, out: Path) -> int:
    from exort.telemetry.rrd_salvage import salvage_rrd

    kept = salvage_rrd(source, out)
    what = "whole" if kept.whole else (f"torn: kept {kept.kept} of {kept.size} bytes, {kept.messages} complete "
                                       "messages")
    print(f"wrote {out} from {source} ({what}; open it with: rerun {out})")
    return 0
