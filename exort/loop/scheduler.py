"""The fixed-rate cycle scheduler: ``realtime``, ``sync``, ``paced`` and ``lockstep`` policies.

    sched = Scheduler(SchedulerConfig(rate_hz=1000.0, policy="realtime"))
    sched.start()                   # real-time settings if asked (exort.loop.realtime_os); first deadline
    while running:
        periods = sched.wait()      # sleep to the next release; periods elapsed since the last one
        ...one cycle, timing its phases into a (len(PHASES),) int64 array of ns...
        sched.record(phase_ns)      # statistics (exort.loop.cycle_stats); real-time safe

``realtime``: absolute deadlines D_k = D_0 + k·P on the monotonic clock; an overrun is counted once and
skipped ahead, and ``wait`` returns the periods elapsed. ``sync``: the driver's SYNC releases each cycle
(CAN with ``bus.sync: kernel``): ``wait`` never sleeps, the read waits for the SYNC; ``release`` gives the
time of the SYNC that began the last cycle. ``paced``: the realtime deadlines for a simulated plant whose
time advances with the loop; ``wait`` always returns 1. ``lockstep``: simulated time, as fast as the CPU
allows, bit-for-bit repeatable. docs/scheduler.md describes them in full.

Units: ns on the monotonic clock, s in the config. ``wait`` and ``record`` are real-time safe (integer
arithmetic, one sleep call, no allocation); ``start`` and ``stop`` are not.
"""

from __future__ import annotations

import contextlib
import os
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from exort.loop.cycle_stats import CycleStats
from exort.loop.realtime_os import RealtimeWarning, apply_realtime, sleep_until
from hal.config_section import Section

#: the rates [Hz] the scheduler holds: periods from 1 s (the CAN session tests' low rates go down to 3 Hz) to
#: 200 µs (above that rate the simulated plant's 5 kHz sub-step and the loop's measured compute time leave
#: nothing to hold it with), each a whole number of microseconds within 1 ppm (``rate_problem``)
MIN_RATE_HZ, MAX_RATE_HZ = 1.0, 5000.0

Policy = Literal["realtime", "sync", "paced", "lockstep"]
POLICIES: tuple[Policy, ...] = ("realtime", "sync", "paced", "lockstep")
Clock = Callable[[], int]
#: policy ``sync``: a SYNC due this close to now [ns] counts as already come (clock rounding, s against ns)
SYNC_SLACK_NS = 1000
SleepUntil = Callable[[int], None]


# ---- configuration ----------------------------------------------------------------------------------
def rate_problem(rate_hz: float) -> str | None:
    """Why the scheduler cannot hold ``rate_hz`` [Hz], in words (None: it can): outside [MIN_RATE_HZ,
    MAX_RATE_HZ], or a period that is not a whole number of microseconds within 1 ppm. A CAN drive takes the
    period as whole microseconds (0x1006, the communication cycle period), so any other period has the drives
    and the loop disagree about it by more than 1 µs a second."""
    if not (np.isfinite(rate_hz) and MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ):
        return f"{rate_hz:g} Hz is outside [{MIN_RATE_HZ:g}, {MAX_RATE_HZ:g}] Hz"
    period_us = 1e6 / rate_hz
    if abs(period_us - round(period_us)) > 1e-6 * period_us:
        return (f"{rate_hz:.10g} Hz has a period of {period_us:.10g} µs, not a whole number of microseconds "
                f"(e.g. {1e6 / round(period_us):.10g} Hz)")
    return None


@dataclass(frozen=True)
class SchedulerConfig:
    """How the loop is paced.

    Attributes:
        rate_hz: cycle rate [Hz]; one the scheduler holds (``rate_problem``).
        policy: ``"realtime"``, ``"sync"``, ``"paced"`` or ``"lockstep"`` (see the module docstring).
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
        problem = rate_problem(self.rate_hz)
        if problem is not None:
            raise ValueError(f"rate_hz: {problem}")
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
        rate = sec.number("rate_hz", 1000.0)
        problem = rate_problem(rate)
        if problem is not None:
            raise sec.error("rate_hz", problem)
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


class Scheduler:
    """Paces a loop at ``config.rate_hz`` with the config's policy (see the module docstring).

    Args:
        config: rate, policy and real-time settings.
        clock: monotonic clock in ns (injectable for tests; default ``time.monotonic_ns``).
        sleep: absolute sleep to a clock value in ns (default ``sleep_until``).
        release: policy ``sync``: when, on ``clock``, the SYNC that began the last cycle came [ns] (the
            driver's, ``CanMotorInterface.last_sync_ns``).
    """

    def __init__(
        self, config: SchedulerConfig, *, clock: Clock = time.monotonic_ns, sleep: SleepUntil = sleep_until,
        release: Clock | None = None,
    ) -> None:
        if (config.policy == "sync") != (release is not None):
            raise ValueError("policy sync, and only it, takes the driver's release (its SYNC's time)")
        self.config = config
        self.release = release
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
        if self.release is not None:
            return self._on_sync(self.release())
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

    def _on_sync(self, last_sync: int) -> int:
        """Policy ``sync``: no sleep. The next SYNC is due one period after ``last_sync``; the SYNCs already
        due by now are queued, and the read skips to the newest of them (an overrun, counted once), so the
        cycle comes that many periods after the last (at least 1). A SYNC due within ``SYNC_SLACK_NS`` counts as
        come: the driver's clock and this one (s and ns) round apart by that much at most."""
        period = self.period_ns
        now = self.clock()
        due = (now - last_sync + SYNC_SLACK_NS) // period  # SYNCs since the last cycle's, already queued
        periods = due if due > 1 else 1
        deadline = last_sync + periods * period
        if due >= 1 and now > deadline:
            self.stats.overruns += 1
            self.stats.skipped += periods - 1
        wake = now if now > deadline else deadline
        self.deadline_ns = deadline
        self.wake_ns = wake
        self.stats.lateness.add(wake - deadline)
        jitter = wake - self._prev_wake_ns - periods * period
        self.stats.jitter.add(jitter if jitter >= 0 else -jitter)
        self._prev_wake_ns = wake
        return periods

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
