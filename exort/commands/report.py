"""``exort report SESSION_DIR``: the clinician's one-page session report (PNG or PDF)."""

from __future__ import annotations

import argparse
from pathlib import Path

from exort.progress import add_arguments as add_progress_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("session", type=Path, help="the session folder (written by exort run)")
    p.add_argument("-o", "--out", type=Path, default=None,
                   help="output file, .png or .pdf (default: SESSION_DIR/report.png)")
    add_progress_arguments(p)


def run(args: argparse.Namespace) -> int:
    from exort.commands.preflight import check_output_file
    from exort.records.report import write_report

    check_output_file("--out", args.out)
    path = write_report(args.session, args.out)
    print(f"wrote {path}")
    return 0
