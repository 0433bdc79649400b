"""The OS side of real-time pacing: absolute sleeps on the monotonic clock and the real-time settings.

``sleep_until(deadline_ns)`` sleeps to an absolute ``time.monotonic_ns()`` value with
``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`` (no drift; the GIL is released while sleeping).
``apply_realtime(config)`` asks for CPU affinity, mlockall and SCHED_FIFO (with ``SCHED_RESET_ON_FORK``) for
the calling thread, and returns what was applied and ONE message naming everything refused and what to
grant (rtprio limit or CAP_SYS_NICE, memlock limit or CAP_IPC_LOCK, a valid CPU list). It never raises
for a refusal: the loop then runs under the normal policy with one ``RealtimeWarning``.

Units: ns on the monotonic clock. ``sleep_until`` is real-time safe (one ctypes call, no allocation);
``apply_realtime`` is start-up only. docs/scheduler.md describes the policies.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import time
from typing import Any, Protocol


class RealtimeSettings(Protocol):
    """What ``apply_realtime`` asks for (``exort.loop.scheduler.SchedulerConfig`` has these)."""

    @property
    def cpus(self) -> tuple[int, ...] | None: ...

    @property
    def lock_memory(self) -> bool: ...

    @property
    def fifo_priority(self) -> int | None: ...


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


def apply_realtime(config: RealtimeSettings) -> tuple[list[str], str | None]:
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
