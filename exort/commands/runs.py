"""``exort runs [FOLDER] [--sql QUERY] [--csv FILE]``: list and query every session record under a folder.

The records become DuckDB views (``exort.records.catalog``): ``sessions``, ``cycles`` and ``events``. Any
record that lacks its Parquet tables gets them first. Without ``--sql`` the command prints the
``sessions`` table. A query runs as given, and its result is printed as a table or written to a CSV file.
Examples and the polars and pandas one-liners that read the same Parquet files: docs/records.md.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from exort.progress import add_arguments as add_progress_arguments

DEFAULT_QUERY = (
    "SELECT started, session, patient, controller, outcome, round(duration_s, 1) AS duration_s, "
    "repetitions_done AS reps, faults, round(peak_torque_nm, 2) AS peak_torque_nm, folder "
    "FROM sessions ORDER BY started, folder"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("folder", nargs="?", type=Path, default=Path("runs"),
                   help="folder holding session records, searched at any depth (default: runs)")
    p.add_argument("--sql", default=None, metavar="QUERY",
                   help="a DuckDB query over the views sessions, cycles and events (default: list the sessions)")
    p.add_argument("--csv", type=Path, default=None, metavar="FILE", help="write the result to FILE as CSV")
    add_progress_arguments(p)


def _text(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def format_table(columns: list[str], rows: list[tuple[Any, ...]]) -> str:
    """Rows as an aligned text table under a header line."""
    cells = [[_text(v) for v in row] for row in rows]
    widths = [max([len(c)] + [len(r[i]) for r in cells]) for i, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in cells]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import duckdb

    from exort.commands.preflight import check_output_file
    from exort.records.catalog import open_catalog
    from hal.errors import ConfigError

    if args.csv is not None:
        check_output_file("--csv", args.csv)
    con = open_catalog(args.folder)
    try:
        result = con.execute(args.sql or DEFAULT_QUERY)
    except duckdb.Error as exc:
        raise ConfigError(f"--sql: {str(exc).splitlines()[0]}") from None
    columns = [d[0] for d in result.description or []]
    rows = result.fetchall()
    if args.csv is not None:
        import csv

        with args.csv.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(columns)
            writer.writerows([[_text(v) for v in row] for row in rows])
        print(f"wrote {args.csv} ({len(rows)} rows)")
    else:
        print(format_table(columns, rows))
    return 0
