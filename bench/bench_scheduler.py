"""Scheduler overhead: wake-up lateness of the ``realtime`` policy against a bare absolute-sleep loop.

Three loops at 1 kHz, run in the same process and *interleaved* in blocks of ``--block`` seconds so
that they share the machine's load and its stalls (these VMs have stalls of their own of up to
~100 ms, so distributions are compared, not maxima):

- ``bare``: ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`` to each deadline D_k = D_0 + k·P,
  nothing else (the baseline);
- ``scheduler, busy-wait 0``: ``Scheduler.wait`` + ``record`` with no busy-wait (sleep straight to D_k);
- ``scheduler, busy-wait B``: the default policy (sleep to D_k − B, spin the rest).

Lateness = wake-up − deadline. The target is p99(scheduler) − p99(bare) ≤ 50 µs. Jitter of the
scheduler (|period − P|) is printed as well.

Run: ``.venv/bin/python bench/bench_scheduler.py [--seconds 20] [--block 1] [--busy-us 100]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from exort.loop.cycle_stats import Histogram
from exort.loop.realtime_os import sleep_until
from exort.loop.scheduler import Scheduler, SchedulerConfig
from exort.telemetry.ring import PHASES

PERIOD_NS = 1_000_000


def bare_block(hist: Histogram, cycles: int) -> None:
    clock = time.monotonic_ns
    deadline = clock()
    for _ in range(cycles):
        deadline += PERIOD_NS
        now = clock()
        if now > deadline:  # same skip-ahead as the scheduler, so a stall does not run cycles back to back
            deadline += -(-(now - deadline) // PERIOD_NS) * PERIOD_NS
        sleep_until(deadline)
        hist.add(clock() - deadline)


def scheduler_block(sched: Scheduler, cycles: int) -> None:
    sched.start()
    phases = np.zeros(len(PHASES), dtype=np.int64)
    for _ in range(cycles):
        sched.wait()
        sched.record(phases)


def line(label: str, h: Histogram, extra: str = "") -> str:
    p = [h.percentile(x) * 1e6 for x in (50, 99, 99.9)]
    return (f"  {label:<28} p50 {p[0]:7.1f}  p99 {p[1]:8.1f}  p99.9 {p[2]:8.1f}  max {h.max_ns / 1e3:9.1f} µs"
            f"  ({h.count} cycles){extra}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="seconds per loop in total")
    ap.add_argument("--block", type=float, default=1.0, help="seconds per interleaved block")
    ap.add_argument("--busy-us", type=float, default=100.0, help="busy-wait of the default policy [µs]")
    args = ap.parse_args()
    cycles = round(args.block * 1000)
    bare = Histogram()
    no_spin = Scheduler(SchedulerConfig(1000.0, "realtime", 0.0))
    spin = Scheduler(SchedulerConfig(1000.0, "realtime", args.busy_us * 1e-6))
    blocks = max(1, round(args.seconds / args.block))
    print(f"scheduler lateness at 1 kHz: {blocks} interleaved blocks of {args.block:g} s per loop", flush=True)
    for b in range(blocks):
        bare_block(bare, cycles)
        scheduler_block(no_spin, cycles)
        scheduler_block(spin, cycles)
        print(f"\r  block {b + 1}/{blocks}", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print(line("bare clock_nanosleep loop", bare))
    for label, s in (("scheduler, busy-wait 0", no_spin), (f"scheduler, busy-wait {args.busy_us:g} µs", spin)):
        st = s.stats
        print(line(label, st.lateness, f", overruns {st.overruns}, skipped {st.skipped}"))
        print(line("   its period jitter", st.jitter))
    for label, s in (("busy-wait 0", no_spin), (f"busy-wait {args.busy_us:g} µs", spin)):
        d = (s.stats.lateness.percentile(99) - bare.percentile(99)) * 1e6
        verdict = "within" if d <= 50.0 else "OVER"
        print(f"  p99 lateness, scheduler ({label}) − bare: {d:+.1f} µs ({verdict} the 50 µs target)")


if __name__ == "__main__":
    main()
