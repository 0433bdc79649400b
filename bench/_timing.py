"""Timing helpers shared by the benchmark scripts: medians of repeated, individually timed calls."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any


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


def timed_calls(obj: Any, method: str) -> list[int]:
    """Wrap ``obj.<method>`` so that every call's duration [ns] is recorded in the returned list."""
    samples: list[int] = []
    inner = getattr(obj, method)
    clock = time.perf_counter_ns

    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = clock()
        out = inner(*args, **kwargs)
        samples.append(clock() - t0)
        return out

    setattr(obj, method, timed)
    return samples


def pinocchio_baseline(model: Any) -> tuple[float, float]:
    """Time ``pinocchio.aba`` and ``computeABADerivatives`` on ``model`` at a fixed state, print both, and
    return their medians [µs]: the yardsticks the benchmarks print their figures against."""
    import numpy as np
    import pinocchio as pin

    q, v, tau = np.array([0.5, 0.3, 0.2, 1.0, 0.1]), np.full(5, 0.2), np.ones(5)
    data = model.createData()
    aba = median_us(lambda: pin.aba(model, data, q, v, tau), 20000)
    derivs = median_us(lambda: pin.computeABADerivatives(model, data, q, v, tau), 20000)
    print("baseline (same run)")
    print(row("pinocchio.aba", aba, "µs"))
    print(row("pinocchio.computeABADerivatives", derivs, "µs"))
    return aba, derivs


def row(label: str, value: float, unit: str, note: str = "") -> str:
    """One aligned line of a benchmark table."""
    return f"  {label:<44} {value:>10.2f} {unit:<6} {note}"
