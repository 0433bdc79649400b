"""Cycle statistics of the scheduler: fixed-size histograms of lateness, jitter and compute times.

Histograms have 1 µs bins up to 50 ms (exact maxima beyond), so a session of any length costs the same
memory, and percentiles are exact to the bin. ``CycleStats.add`` only copies a cycle's phase times into a
preallocated buffer; every ``FOLD_CYCLES`` cycles (and whenever the phase or compute statistics are read)
the buffer is folded into the histograms at once (``CycleStats.fold``, about 0.1 ms). Lateness and jitter
go into their histograms cycle by cycle (``Scheduler.wait``).

Units: ns inside, µs in ``summary()``. ``Histogram.add`` and ``CycleStats.add`` are real-time safe.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from exort.telemetry.ring import PHASES

#: cycles whose phase times ``Scheduler.record`` buffers before ``CycleStats.fold`` bins them
FOLD_CYCLES = 256


class Histogram:
    """Counts of non-negative durations in 1 µs bins up to ``max_ns``, with the exact maximum and sum.

    ``add`` is real-time safe (a few integer operations). Values above ``max_ns`` land in the last bin.
    """

    def __init__(self, max_ns: int = 50_000_000, bin_ns: int = 1000) -> None:
        self.bin_ns = bin_ns
        self.counts: list[int] = [0] * (max_ns // bin_ns + 1)  # a list: += 1 on it is ~10x cheaper than numpy's
        self._last = len(self.counts) - 1
        self.count = 0
        self.total_ns = 0
        self.max_ns = 0

    def add(self, value_ns: int) -> None:
        v = value_ns if value_ns > 0 else 0
        b = v // self.bin_ns
        self.counts[b if b < self._last else self._last] += 1
        self.count += 1
        self.total_ns += v
        if v > self.max_ns:
            self.max_ns = v

    def add_many(self, values_ns: NDArray[np.int64]) -> None:
        """``add`` each of ``values_ns`` [ns] (the order does not matter). Allocates small temporaries:
        for batches, not for every cycle."""
        if values_ns.size == 0:
            return
        v = np.maximum(values_ns, 0)
        bins, counts = np.unique(np.minimum(v // self.bin_ns, self._last), return_counts=True)
        hist = self.counts
        for b, c in zip(bins.tolist(), counts.tolist(), strict=True):
            hist[b] += c
        self.count += v.size
        self.total_ns += int(v.sum())
        self.max_ns = max(self.max_ns, int(v.max()))

    def percentile(self, p: float) -> float:
        """The p-th percentile [s]: the upper edge of its bin, capped at the exact maximum (and the maximum
        when it falls in the overflow bin); 0 when empty."""
        if self.count == 0:
            return 0.0
        rank = max(1, int(np.ceil(p / 100.0 * self.count)))
        b = int(np.searchsorted(np.cumsum(self.counts), rank))
        if b >= self._last:  # the overflow bin: all we know is the exact maximum
            return self.max_ns / 1e9
        return min((b + 1) * self.bin_ns, self.max_ns) / 1e9

    def summary(self) -> dict[str, float]:
        """p50, p99, max and mean [s]."""
        mean = self.total_ns / self.count / 1e9 if self.count else 0.0
        return {"p50": self.percentile(50), "p99": self.percentile(99), "max": self.max_ns / 1e9, "mean": mean}


class CycleStats:
    """Statistics of one run: period jitter, lateness, compute per phase and in total, overruns.

    Args:
        period_ns: the nominal period [ns].
        compute_is_phase_sum: a cycle's compute time is the sum of its phase times (lockstep, where
            ``record`` passes no compute time) instead of the measured time from wake-up to ``record``.

    Attributes:
        cycles: cycles recorded.
        overruns: cycles whose work (plus sleep) ran past the next release.
        skipped: releases skipped by skip-ahead after overruns.
        jitter: |actual period − nominal period| of successive wake-ups.
        lateness: wake-up time − deadline.
        compute: wake-up to ``record`` (the cycle's work); folded first when read.
        phases: one histogram per ``PHASES`` entry; folded first when read.

    ``add`` is the real-time part; ``fold``, ``compute``, ``phases`` and ``summary`` belong to the loop's
    thread (or to after the run): they empty the buffer ``add`` fills.
    """

    def __init__(self, period_ns: int, *, compute_is_phase_sum: bool = False) -> None:
        self.period_ns = period_ns
        self.compute_is_phase_sum = compute_is_phase_sum
        self.cycles = 0
        self.overruns = 0
        self.skipped = 0
        self.jitter = Histogram()
        self.lateness = Histogram()
        self._compute = Histogram()
        self._phases = {p: Histogram() for p in PHASES}
        self._phase_list = [self._phases[p] for p in PHASES]
        self._buf_phases = np.zeros((FOLD_CYCLES, len(PHASES)), dtype=np.int64)
        self._buf_compute = np.zeros(FOLD_CYCLES, dtype=np.int64)
        self._pending = 0  # buffered cycles not yet in the histograms

    def add(self, phase_ns: NDArray[np.int64], compute_ns: int = 0) -> None:
        """Record one cycle: its per-phase compute times [ns] (in ``PHASES`` order) and its compute time
        [ns] (ignored with ``compute_is_phase_sum``). Real-time safe: two copies into preallocated
        buffers, and every ``FOLD_CYCLES`` cycles one ``fold``."""
        k = self._pending
        self._buf_phases[k] = phase_ns
        self._buf_compute[k] = compute_ns
        self.cycles += 1
        self._pending = k + 1
        if k + 1 == FOLD_CYCLES:
            self.fold()

    def fold(self) -> None:
        """Bin the buffered cycles into the phase and compute histograms (allocates; about 0.1 ms)."""
        k = self._pending
        if k == 0:
            return
        rows = self._buf_phases[:k]
        for j, h in enumerate(self._phase_list):
            h.add_many(rows[:, j])
        self._compute.add_many(rows.sum(axis=1) if self.compute_is_phase_sum else self._buf_compute[:k])
        self._pending = 0

    @property
    def compute(self) -> Histogram:
        """Compute time per cycle (see the class docstring)."""
        self.fold()
        return self._compute

    @property
    def phases(self) -> dict[str, Histogram]:
        """One histogram per ``PHASES`` entry."""
        self.fold()
        return self._phases

    def summary(self) -> dict[str, Any]:
        """A plain dict (JSON-ready, seconds) of everything above."""
        self.fold()
        return {
            "cycles": self.cycles,
            "overruns": self.overruns,
            "skipped": self.skipped,
            "period_s": self.period_ns / 1e9,
            "jitter_s": self.jitter.summary(),
            "lateness_s": self.lateness.summary(),
            "compute_s": self._compute.summary(),
            "phases_s": {p: h.summary() for p, h in self._phases.items()},
        }


# ---- the scheduler ----------------------------------------------------------------------------------
