"""Real time under load: a realtime therapy session on one core while CPU and I/O stress run on the other,
against a bare ``clock_nanosleep`` loop under the same stress, in the same run.

- Stress (``--stress-cpus``, default every CPU but the loop's): per CPU one busy Python process, and one
  I/O process that writes, fsyncs and re-reads 8 MiB files in a temporary folder. They are started before
  the bare loop and stopped (by their pids) after the session.
- Bare loop: ``--seconds`` of absolute sleeps to D_k = D_0 + k·P at 1 kHz with the session's real-time
  settings (SCHED_FIFO, mlockall, pinned to the loop CPU, where permitted), nothing else.
- Session: ``exort run``'s simulator with the ``realtime`` policy, SCHED_FIFO 80, mlockall and the same CPU
  (a deploy config written for the run), the session repeated until ``--seconds`` of cycles have run.

Reported for both: deadline misses (cycles that began after the next release: the scheduler's overruns;
for the bare loop a wake-up past the next deadline), lateness p99 / p99.9 / max [µs], and for the session
the compute share of the period (compute p50 / p99 / max ÷ period). Whether SCHED_FIFO, mlockall and the
CPU pinning were granted is printed, and, to tell the causes apart: the session's cycles that ended past
the next release, split into those that woke up late and those whose compute ran long, and both loops'
page faults, involuntary context switches and garbage collections (the session's over its cycles).
Targets: p99(session) − p99(bare) ≤ 50 µs, misses(session) ≤ misses(bare). An isolated CPU (isolcpus /
cpusets) is not set up here; the loop CPU is shared with the kernel's own work.

Run: ``.venv/bin/python bench/bench_rt_load.py [--seconds 600] [--session reach_to_mouth] [--cpu N]``
"""

from __future__ import annotations

import argparse
import gc
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from exort.assembly.build import assemble, default_controller
from exort.loop.cycle_stats import Histogram
from exort.loop.realtime_os import apply_realtime, sleep_until
from exort.loop.scheduler import Scheduler, SchedulerConfig

PERIOD_NS = 1_000_000
CPU_STRESS = """import os, sys
os.sched_setaffinity(0, {int(sys.argv[1])})
x = 1.0
while True:
    x = x * 1.0000001 + 1e-9
"""
IO_STRESS = """import os, sys
os.sched_setaffinity(0, {int(sys.argv[1])})
path = os.path.join(sys.argv[2], f"stress-{os.getpid()}.bin")
block = os.urandom(1 << 20)
while True:
    with open(path, "wb") as f:
        for _ in range(8):
            f.write(block)
        f.flush()
        os.fsync(f.fileno())
    with open(path, "rb") as f:
        while f.read(1 << 20):
            pass
"""


def start_stress(cpus: list[int], folder: str) -> list[subprocess.Popen[bytes]]:
    """One CPU and one I/O stress process per CPU in ``cpus``."""
    procs = []
    for cpu in cpus:
        for code in (CPU_STRESS, IO_STRESS):
            procs.append(subprocess.Popen([sys.executable, "-c", code, str(cpu), folder]))
    return procs


def stop_stress(procs: list[subprocess.Popen[bytes]]) -> None:
    for p in procs:
        p.send_signal(signal.SIGTERM)
    for p in procs:
        p.wait(timeout=10)


def thread_usage() -> tuple[int, int, int, int]:
    """(minor page faults, major page faults, involuntary context switches, garbage collections) of the
    calling thread (the collections: of the process) so far."""
    u = resource.getrusage(resource.RUSAGE_THREAD)
    return u.ru_minflt, u.ru_majflt, u.ru_nivcsw, sum(g["collections"] for g in gc.get_stats())


def usage_since(before: tuple[int, int, int, int]) -> str:
    minor, major, preempted, collections = (b - a for a, b in zip(before, thread_usage(), strict=True))
    return (f"{minor} minor / {major} major page faults, {preempted} involuntary context switches, "
            f"{collections} garbage collections")


def bare_loop(seconds: float) -> tuple[Histogram, int]:
    """(lateness histogram, misses) of a bare absolute-sleep loop at 1 kHz (skip-ahead as the scheduler)."""
    hist, misses = Histogram(), 0
    clock = time.monotonic_ns
    deadline = clock()
    for _ in range(round(seconds * 1e9 / PERIOD_NS)):
        deadline += PERIOD_NS
        now = clock()
        if now > deadline:
            misses += 1
            deadline += -(-(now - deadline) // PERIOD_NS) * PERIOD_NS
        sleep_until(deadline)
        hist.add(clock() - deadline)
    return hist, misses


def merge(into: Histogram, h: Histogram) -> None:
    into.counts = [a + b for a, b in zip(into.counts, h.counts, strict=True)]
    into.count += h.count
    into.total_ns += h.total_ns
    into.max_ns = max(into.max_ns, h.max_ns)


def count_above(h: Histogram, threshold_ns: float) -> int:
    """How many of ``h``'s values lie in bins above ``threshold_ns``."""
    return sum(h.counts[int(threshold_ns // h.bin_ns) + 1:])


def watch_misses(sched: Scheduler, causes: dict[str, int], usage: list[tuple[int, int, int, int]]) -> None:
    """Count each cycle that ends past the next release, by cause: woke up late (more than half a period:
    the wait, as the bare loop misses) or ran long (the compute, stalled or not); ``usage`` gets the thread's
    ``thread_usage`` at the end of the first cycle."""
    inner, clock = sched.record, sched.clock

    def record(phase_ns: Any) -> None:
        inner(phase_ns)
        if not usage:
            usage.append(thread_usage())
        if clock() - sched.deadline_ns > PERIOD_NS:
            late = sched.wake_ns - sched.deadline_ns > PERIOD_NS // 2
            causes["woke late" if late else "ran long"] = causes.get("woke late" if late else "ran long", 0) + 1

    sched.record = record  # type: ignore[method-assign]


def session_runs(seconds: float, session: str, deploy: Path) -> tuple[Histogram, Histogram, int, list[str],
                                                                         dict[str, int]]:
    """(lateness, compute, overruns, outcomes, the causes of cycles ending past the next release) of the
    session repeated until ``seconds`` of cycles ran."""
    lateness, compute, overruns, outcomes, causes = Histogram(), Histogram(), 0, [], {}
    left = round(seconds * 1e9 / PERIOD_NS)
    while left > 0:
        run = assemble(session=session, controller=default_controller(), deploy=str(deploy))
        usage: list[tuple[int, int, int, int]] = []
        watch_misses(run.loop.scheduler, causes, usage)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            outcomes.append(run.loop.run(max_cycles=left))
        outcomes.append(f"cycles: {usage_since(usage[0])}")
        outcomes += [f"warning: {w.message}" for w in caught]
        run.loop.joints.shutdown()
        st = run.loop.scheduler.stats
        merge(lateness, st.lateness)
        merge(compute, st.compute)
        overruns += st.overruns
        left -= st.cycles
    return lateness, compute, overruns, outcomes, causes


def line(label: str, h: Histogram, misses: int) -> str:
    p99, p999 = (h.percentile(x) * 1e6 for x in (99, 99.9))
    return (f"  {label:<26} misses {misses:6d}   lateness p99 {p99:8.1f}  p99.9 {p999:8.1f}  "
            f"max {h.max_ns / 1e3:9.1f} µs  ({h.count} cycles)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=600.0, help="seconds of each loop (default 10 min)")
    ap.add_argument("--session", default="reach_to_mouth")
    ap.add_argument("--cpu", type=int, default=None, help="the loop's CPU (default: the last one allowed)")
    ap.add_argument("--busy-wait-us", type=float, default=100.0, help="the session's busy wait [µs] (default 100)")
    args = ap.parse_args()
    allowed = sorted(os.sched_getaffinity(0))
    cpu = allowed[-1] if args.cpu is None else args.cpu
    others = [c for c in allowed if c != cpu] or [cpu]
    config = SchedulerConfig(1000.0, "realtime", args.busy_wait_us * 1e-6, fifo_priority=80, lock_memory=True,
                             cpus=(cpu,))
    with tempfile.TemporaryDirectory(prefix="exort-rtload-") as folder:
        deploy = Path(folder) / "deploy.yaml"
        deploy.write_text(yaml.safe_dump({"scheduler": {
            "rate_hz": 1000, "policy": "realtime", "busy_wait_us": args.busy_wait_us, "fifo_priority": 80,
            "lock_memory": True, "cpus": [cpu]}, "plant": {"rate_hz": 5000}}))
        before = (os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0))
        procs = start_stress(others, folder)
        try:
            applied, warning = apply_realtime(config)
            usage = thread_usage()
            bare, bare_misses = bare_loop(args.seconds)
            bare_usage = usage_since(usage)
            os.sched_setscheduler(0, before[0], before[1])
            os.sched_setaffinity(0, before[2])
            lateness, compute, overruns, outcomes, causes = session_runs(args.seconds, args.session, deploy)
        finally:
            stop_stress(procs)
    print(f"real time under load: loop on CPU {cpu}, CPU + I/O stress on CPUs {others}, {args.seconds:g} s each")
    print(f"  real-time settings: {', '.join(applied) or 'none granted'}" + (f" ({warning})" if warning else ""))
    print(line("bare clock_nanosleep loop", bare, bare_misses))
    print(line(f"session {args.session}", lateness, overruns))
    share = [compute.percentile(x) * 1e9 / PERIOD_NS * 100 for x in (50, 99)]
    print(f"  session compute share of the 1 ms period: p50 {share[0]:.1f} %, p99 {share[1]:.1f} %, "
          f"max {compute.max_ns / PERIOD_NS * 100:.1f} %")
    d = (lateness.percentile(99) - bare.percentile(99)) * 1e6
    print(f"  p99 lateness, session − bare: {d:+.1f} µs ({'within' if d <= 50 else 'OVER'} the 50 µs target); "
          f"misses {overruns} vs {bare_misses} ({'within' if overruns <= bare_misses else 'OVER'} the target)")
    print(f"  session outcomes: {'; '.join(sorted(set(outcomes)))}")
    print(f"  session cycles ending past the next release: {causes or 'none'}; bare loop: {bare_usage}")
    edge = PERIOD_NS - compute.percentile(50) * 1e9
    print(f"  wake-ups later than the period − the session's median compute ({edge / 1e3:.0f} µs, late enough to "
          f"miss with that compute): bare loop {count_above(bare, edge)}, session {count_above(lateness, edge)}")


if __name__ == "__main__":
    main()
