"""``exort replay SESSION_DIR``: the session record as a Rerun .rrd with the default blueprint."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("session", type=Path, help="the session folder (written by exort run)")
    p.add_argument("-o", "--out", type=Path, default=None, help="output .rrd (default: SESSION_DIR/replay.rrd)")
    p.add_argument("--no-3d", action="store_true", help="leave out the 3D arms (smaller file)")


def run(args: argparse.Namespace) -> int:
    from exort.commands.preflight import check_output_file
    from exort.records.replay import replay
    from hal.errors import ConfigError

    if args.out is not None and args.out.suffix != ".rrd":
        raise ConfigError(f"--out {args.out}: the file name must end in .rrd")
    check_output_file("--out", args.out)
    path = replay(args.session, args.out, with_robot=not args.no_3d)
    print(f"wrote {path} (open it with: rerun {path})")
    return 0
