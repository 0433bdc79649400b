"""Query cost of a session record's Parquet with DuckDB, beside a plain read of the same file.

Runs the default session (78.9 s of session time at 1 kHz) with ``exort run --fast --rerun off`` into a
temporary folder, so that its close writes ``cycles.parquet`` and ``events.parquet``. Then times, each
as the median of ``--repeats`` fresh DuckDB connections (cold: the connection and the file scan
included, as a user's one-off query pays them):

- a full scan into Arrow (``SELECT *``), the baseline;
- peak |torque| per exercise and joint, and RMS tracking error per exercise (aggregations);
- faults by cause over the events table;
- ``exort runs``' catalog: ``open_catalog`` (finding the record, its ``sessions`` row) plus one query.

Target (issue 20): a 60 s session's Parquet queried in under 1 s.

Run: ``.venv/bin/python bench/bench_records.py [--repeats 15]``
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import duckdb

sys.path.insert(0, str(Path(__file__).parent))
from _timing import row

from exort.records.catalog import open_catalog
from exort.records.parquet import CYCLES_PARQUET, EVENTS_PARQUET

QUERIES = {
    "full scan to Arrow (baseline)": "SELECT * FROM '{cycles}'",
    "peak |tau| per exercise, 5 joints": (
        "SELECT exercise, max(abs(\"tau.shoulder_flexion\")), max(abs(\"tau.shoulder_abduction\")), "
        "max(abs(\"tau.shoulder_rotation\")), max(abs(\"tau.elbow_flexion\")), "
        "max(abs(\"tau.forearm_pronation\")) FROM '{cycles}' GROUP BY exercise"
    ),
    "RMS error per exercise (elbow)": (
        "SELECT exercise, sqrt(avg(pow(\"q.elbow_flexion\" - \"q_d.elbow_flexion\", 2))) "
        "FROM '{cycles}' GROUP BY exercise"
    ),
    "events by kind": "SELECT kind, count(*) FROM '{events}' GROUP BY kind",
}


def median_s(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn`` [s] over ``repeats`` calls, each timed on its own."""
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "record"
        subprocess.run([sys.executable, "-m", "exort", "run", "--fast", "--quiet", "--rerun", "off",
                        "--out", str(out)], check=True, stdout=subprocess.DEVNULL)
        cycles, events = out / CYCLES_PARQUET, out / EVENTS_PARQUET
        rows = duckdb.sql(f"SELECT count(*) FROM '{cycles}'").fetchall()[0]
        width = len(duckdb.sql(f"SELECT * FROM '{cycles}' LIMIT 1").columns)
        print(f"record: {rows[0]} cycles x {width} columns, "
              f"{cycles.stat().st_size / 1e6:.2f} MB Parquet (median of {args.repeats}, fresh connection each)")
        for label, sql in QUERIES.items():
            query = sql.format(cycles=cycles, events=events)
            seconds = median_s(lambda q=query: duckdb.connect().sql(q).arrow(), args.repeats)
            print(row(label, seconds * 1e3, "ms"))
        catalog = median_s(lambda: open_catalog(tmp).sql("SELECT session, peak_torque_nm FROM sessions").fetchall(),
                           args.repeats)
        print(row("exort runs catalog + sessions query", catalog * 1e3, "ms"))


if __name__ == "__main__":
    main()
