"""Timing helpers shared by the benchmark scripts: medians of repeated, individually timed calls."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_us(fn: Callable[[], object], repeats: int = 2000, warmup: int = 200) -> float:
    """Median wall time of one call of ``fn`` [µs], each call timed on its own."""
    for _ in range(warmup):
        fn()
    samples = []
    clock = time.perf_counter_ns
    for _ in range(repeats):
        t0 = clock()
        fn()
        samples.append(clock() - t0)
    return statistics.median(samples) / 1e3


def row(label: str, value: float, unit: str, note: str = "") -> str:
    """One aligned line of a benchmark table."""
    return f"  {label:<44} {value:>10.2f} {unit:<6} {note}"
