"""The fixed-rate cycle scheduler: ``realtime``, ``paced`` and ``lockstep`` policies, and cycle statistics.

Use::

    sched = Scheduler(SchedulerConfig(rate_hz=1000.0, policy="realtime"))
    sched.start()                   # applies SCHED_FIFO / mlockall / affinity if asked; first deadline
    while running:
        periods = sched.wait()      # sleep to the next release; periods elapsed since the last one
        ...one cycle, timing its phases into a (len(PHASES),) int64 array of ns...
        sched.record(phase_ns)      # statistics; real-time safe
    sched.stats.summary()           # jitter, lateness, compute per phase, overruns

Policies:

- ``realtime``: cycle k is released at the absolute deadline D_k = D_0 + k·P on the monotonic clock.
  ``wait`` sleeps (``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)``) until ``busy_wait_s`` before
  the deadline and spins the rest, which removes the kernel's timer slack (50 µs by default for a
  normal thread). If, when ``wait`` is called, the next deadline has already passed, the previous
  cycle *overran*: it is counted once, and the scheduler skips ahead to the first deadline still in
  the future (the skipped releases are counted in ``skipped``) instead of running late cycles back to
  back. ``wait`` returns how many periods have passed since the previous release (1, or more after a
  skip) so the loop can advance its reference by the time really elapsed.
- ``paced``: for a simulated plant whose time advances with the loop (``SimJointInterface`` with the
  lockstep clock): cycles are released at the same absolute deadlines as ``realtime``, and an overrun
  is counted and skipped ahead the same way, but ``wait`` always returns 1: the simulated world pauses
  while the loop is stalled (as a simulator with a real-time factor does) instead of running on with the
  command held. A session then runs in real time on a machine that can keep up, and a host that stalls
  the process (a shared VM) slows the session down rather than degrading the control; the overruns and
  the wall time still show in the statistics. Never for real hardware (``exort run`` refuses it on CAN).
- ``lockstep``: simulated time; ``wait`` returns 1 at once. Time comes from the cycle count, so a run
  is bit-for-bit repeatable. Lateness, jitter and overruns are zero by definition; compute times are
  still measured.

Statistics are fixed-size histograms with 1 µs bins up to 50 ms (exact maxima beyond), so a session of any
length costs the same memory. Percentiles are exact to the bin (1 µs). ``record`` only copies the cycle's
phase times into a preallocated buffer; every ``FOLD_CYCLES`` cycles (and whenever the phase or compute
statistics are read) the buffer is folded into the histograms at once (``CycleStats.fold``, about 0.1 ms).
Lateness and jitter (``wait``) go into their histograms cycle by cycle.

Real-time settings (``fifo_priority``, ``lock_memory``, ``cpus``) are applied by ``start`` only when the
config asks, to the thread that calls it (the loop's); ``stop`` gives that thread back the policy and CPUs
it had (the memory stays locked). Anything the OS refuses is collected into ONE ``RealtimeWarning`` that
says what to grant (rtprio limit or CAP_SYS_NICE, memlock limit or CAP_IPC_LOCK, a valid CPU list); it
never crashes.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from exort.telemetry.ring import PHASES
from hal.config_section import Section

Policy = Literal["realtime", "paced", "lockstep"]
POLICIES: tuple[Policy, ...] = ("realtime", "paced", "lockstep")
Clock = Callable[[], int]
SleepUntil = Callable[[int], None]


class RealtimeWarning(UserWarning):
    """Real-time settings were asked for but the OS did not grant them."""


# ---- sleeping ---------------------------------------------------------------------------------------
class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _load_libc() -> Any:
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6", use_errno=True)
        libc.clock_nanosleep  # noqa: B018  (probe: absent on some platforms)
    except (OSError, AttributeError):
        return None
    return libc


_LIBC = _load_libc()
_CLOCK_MONOTONIC = getattr(time, "CLOCK_MONOTONIC", 1)
_TIMER_ABSTIME = 1


def sleep_until(deadline_ns: int) -> None:
    """Sleep until ``time.monotonic_ns()`` reaches ``deadline_ns`` (absolute; no drift).

    Uses ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`` through ctypes (the GIL is released while
    sleeping); falls back to ``time.sleep`` of the remaining interval where that is unavailable.
    """
    if _LIBC is not None:
        ts = _Timespec(deadline_ns // 1_000_000_000, deadline_ns % 1_000_000_000)
        while _LIBC.clock_nanosleep(_CLOCK_MONOTONIC, _TIMER_ABSTIME, ctypes.byref(ts), None) == 4:
            pass  # EINTR: a signal arrived; sleep on to the same absolute deadline
        return
    remaining = deadline_ns - time.monotonic_ns()
    if remaining > 0:
        time.sleep(remaining / 1e9)


# ---- configuration ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class SchedulerConfig:
    """How the loop is paced.

    Attributes:
        rate_hz: cycle rate [Hz].
        policy: ``"realtime"``, ``"paced"`` or ``"lockstep"`` (see the module docstring).
        busy_wait_s: spin this long before each deadline instead of sleeping [s] (realtime, paced).
        fifo_priority: SCHED_FIFO priority 1..99 to request, or None to leave the policy alone.
        lock_memory: call ``mlockall(MCL_CURRENT | MCL_FUTURE)`` so the loop never page-faults.
        cpus: pin the process to these CPU indices, or None.
    """

    rate_hz: float = 1000.0
    policy: Policy = "realtime"
    busy_wait_s: float = 100e-6
    fifo_priority: int | None = None
    lock_memory: bool = False
    cpus: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if not (self.rate_hz > 0 and np.isfinite(self.rate_hz)):
            raise ValueError(f"rate_hz must be a positive number, not {self.rate_hz}")
        if self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {', '.join(POLICIES)}, not {self.policy!r}")
        if not 0.0 <= self.busy_wait_s < 1.0 / self.rate_hz:
            raise ValueError(f"busy_wait_s {self.busy_wait_s} must be in [0, one period {1.0 / self.rate_hz})")
        if self.fifo_priority is not None and not 1 <= self.fifo_priority <= 99:
            raise ValueError(f"fifo_priority {self.fifo_priority} must be in 1..99")

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate_hz)

    @classmethod
    def from_section(cls, sec: Section) -> SchedulerConfig:
        """Read a ``scheduler:`` section (keys: rate_hz, policy, busy_wait_us, fifo_priority,
        lock_memory, cpus). Errors name the file and the key."""
        rate = sec.number("rate_hz", 1000.0, lo=1.0, hi=100_000.0)
        policy = sec.choice("policy", POLICIES, "realtime")
        busy_us = sec.number("busy_wait_us", 100.0, lo=0.0, hi=1e6 / rate - 1.0)
        prio = sec.take("fifo_priority", (int, type(None)), None)
        if prio is not None and not 1 <= prio <= 99:
            raise sec.error("fifo_priority", f"{prio} is not in 1..99")
        lock = sec.take("lock_memory", bool, False)
        cpus = sec.take("cpus", (list, type(None)), None)
        if cpus is not None and not all(isinstance(c, int) and not isinstance(c, bool) and c >= 0 for c in cpus):
            raise sec.error("cpus", f"expected a list of CPU indices, got {cpus!r}")  # true is no CPU 1
        if cpus == []:  # no CPU at all: the OS refuses it at start() and the loop runs unpinned, with a warning
            raise sec.error("cpus", "give at least one CPU index (or leave the key out)")
        sec.done()
        return cls(rate, policy, busy_us * 1e-6, prio, lock, tuple(cpus) if cpus is not None else None)  # type: ignore[arg-type]


def apply_realtime(config: SchedulerConfig) -> tuple[list[str], str | None]:
    """Apply the real-time settings the config asks for, to the calling thread (affinity, policy) and the
    process (mlockall). SCHED_FIFO is set with ``SCHED_RESET_ON_FORK``: threads and processes started from
    this thread afterwards run under the normal policy.

    Returns:
        (what was applied, one warning message naming everything refused and what to grant, or None).
    """
    applied: list[str] = []
    refused: list[str] = []
    if config.cpus is not None:
        try:
            os.sched_setaffinity(0, config.cpus)
            applied.append(f"affinity {list(config.cpus)}")
        except (OSError, ValueError, AttributeError) as exc:
            refused.append(f"CPU affinity {list(config.cpus)} ({exc}; use CPUs from 0..{(os.cpu_count() or 1) - 1})")
    if config.lock_memory:
        libc = _LIBC
        if libc is None or not hasattr(libc, "mlockall"):
            refused.append("mlockall (not available on this platform)")
        elif libc.mlockall(1 | 2) != 0:  # MCL_CURRENT | MCL_FUTURE
            err = ctypes.get_errno()
            refused.append(
                f"mlockall ({os.strerror(err)}; raise the memlock limit, e.g. 'memlock unlimited' in "
                f"/etc/security/limits.d/, or grant CAP_IPC_LOCK)"
            )
        else:
            applied.append("mlockall")
    if config.fifo_priority is not None:
        try:
            # SCHED_RESET_ON_FORK: a thread or process started from the loop's thread (a writer, a dump) gets
            # the normal policy, never the loop's priority
            os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(config.fifo_priority))
            applied.append(f"SCHED_FIFO {config.fifo_priority}")
        except (OSError, AttributeError) as exc:
            refused.append(
                f"SCHED_FIFO priority {config.fifo_priority} ({exc}; grant an rtprio limit >= "
                f"{config.fifo_priority}, e.g. '@realtime - rtprio 99' in /etc/security/limits.d/, "
                f"or CAP_SYS_NICE: sudo setcap cap_sys_nice+ep <python>)"
            )
    if not refused:
        return applied, None
    return applied, "real-time settings not granted, running without them: " + "; ".join(refused)


# ---- statistics -------------------------------------------------------------------------------------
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
class Scheduler:
    """Paces a loop at ``config.rate_hz`` with the config's policy (see the module docstring).

    Args:
        config: rate, policy and real-time settings.
        clock: monotonic clock in ns (injectable for tests; default ``time.monotonic_ns``).
        sleep: absolute sleep to a clock value in ns (default ``sleep_until``).
    """

    def __init__(
        self, config: SchedulerConfig, *, clock: Clock = time.monotonic_ns, sleep: SleepUntil = sleep_until
    ) -> None:
        self.config = config
        self.period_ns = config.period_ns
        self.busy_ns = round(config.busy_wait_s * 1e9)
        self.lockstep = config.policy == "lockstep"
        self.paced = config.policy == "paced"  # simulated time paced to the wall clock
        self.clock = clock
        self.sleep = sleep
        self.stats = CycleStats(self.period_ns, compute_is_phase_sum=self.lockstep)
        self.applied: list[str] = []
        self.realtime_warning: str | None = None
        self.deadline_ns = 0
        self.wake_ns = 0
        self._prev_wake_ns = -1
        self._first = True
        self.started = False
        self._before: tuple[int, os.sched_param, set[int]] | None = None  # what ``start`` changed, for ``stop``

    def start(self) -> None:
        """Apply the real-time settings (realtime policy; one ``RealtimeWarning`` if refused). The first
        ``wait`` then returns at once and sets D_0; the deadlines follow from it."""
        if not self.lockstep and (
            self.config.fifo_priority is not None or self.config.lock_memory or self.config.cpus is not None
        ):
            self._before = (os.sched_getscheduler(0), os.sched_getparam(0), os.sched_getaffinity(0))
            self.applied, self.realtime_warning = apply_realtime(self.config)
            if self.realtime_warning:
                warnings.warn(self.realtime_warning, RealtimeWarning, stacklevel=2)
        self.deadline_ns = self.clock()
        self._prev_wake_ns = -1
        self._first = True
        self.started = True

    def stop(self) -> None:
        """Give the calling thread back the scheduling policy and CPUs it had before ``start`` applied the
        real-time settings (nothing when none were applied). Idempotent; never raises."""
        if self._before is None:
            return
        policy, param, cpus = self._before
        self._before = None
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, policy, param)
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, cpus)

    def wait(self) -> int:
        """Block until the next release; return the number of periods since the previous release.

        Real-time safe: integer arithmetic and one sleep call; no allocation.
        """
        if self.lockstep:
            return 1
        if self._first:  # the first cycle is released at once (right after the joints were activated)
            self._first = False
            self.deadline_ns = self.wake_ns = self._prev_wake_ns = self.clock()
            self.stats.lateness.add(0)
            return 1
        period = self.period_ns
        deadline = self.deadline_ns + period
        now = self.clock()
        periods = 1
        if now > deadline:  # the previous cycle overran: skip ahead to the next future release
            missed = -(-(now - deadline) // period)
            deadline += missed * period
            periods += missed
            self.stats.overruns += 1
            self.stats.skipped += missed
        if deadline - now > self.busy_ns:
            self.sleep(deadline - self.busy_ns)
        now = self.clock()
        while now < deadline:
            now = self.clock()
        self.deadline_ns = deadline
        self.wake_ns = now
        self.stats.lateness.add(now - deadline)
        if self._prev_wake_ns >= 0:
            jitter = now - self._prev_wake_ns - periods * period
            self.stats.jitter.add(jitter if jitter >= 0 else -jitter)
        self._prev_wake_ns = now
        return 1 if self.paced else periods

    def record(self, phase_ns: NDArray[np.int64]) -> None:
        """Record one cycle: its per-phase compute times [ns] (in ``PHASES`` order) and, under realtime,
        the time from wake-up to now (under lockstep the compute time is the phases' sum). Real-time safe
        (``CycleStats.add``)."""
        if self.lockstep:
            self.stats.add(phase_ns)
        else:
            self.stats.add(phase_ns, self.clock() - self.wake_ns)

    @property
    def lateness_s(self) -> float:
        """How late the current cycle woke up [s] (0 under lockstep)."""
        return 0.0 if self.lockstep else (self.wake_ns - self.deadline_ns) / 1e9
