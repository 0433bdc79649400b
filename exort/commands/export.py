"""``exort export SESSION_DIR [--csv FILE]``: a session record's per-cycle table as CSV.

The record keeps its table as raw float64 rows (``exort.records.record``); this writes them as a CSV with the
column labels as header and every value at 17 significant digits (``%.17g``: the float64 exactly), with
a progress bar on long records.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from exort.progress import add_arguments as add_progress_arguments

#: rows formatted per write
_CHUNK = 4096


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("session", type=Path, help="the session folder (written by exort run)")
    p.add_argument("--csv", type=Path, default=None, metavar="FILE",
                   help="CSV file to write (default: SESSION_DIR/cycles.csv)")
    add_progress_arguments(p)


def run(args: argparse.Namespace) -> int:
    from exort.commands.preflight import check_output_file
    from exort.progress import progress
    from exort.records.replay import read_recorded_session

    check_output_file("--csv", args.csv)
    rec = read_recorded_session(args.session)
    out: Path = args.csv if args.csv is not None else rec.folder / "cycles.csv"
    labels = rec.labels
    rows = rec.rows
    row_fmt = ",".join(["%.17g"] * len(labels)) + "\n"
    with out.open("w") as fh, progress(len(rows), f"export {out.name}", unit=" rows") as bar:
        fh.write(",".join(labels) + "\n")
        for start in range(0, len(rows), _CHUNK):
            chunk = rows[start: start + _CHUNK]
            fh.write((row_fmt * len(chunk)) % tuple(chunk.ravel().tolist()))
            bar.update_to(start + len(chunk))
    print(f"wrote {out} ({len(rows)} rows × {len(labels)} columns)")
    return 0
