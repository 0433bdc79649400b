"""A background thread that drains one ring reader at a fixed rate into a consumer.

Used by the Rerun writer and the flight recorder. The thread wakes every 1/``rate_hz`` s, takes every
unread row (``RingReader.drain``) and hands the block to the consumer. It never touches the control
loop: if the consumer is slow, the ring overwrites the oldest rows and ``drain`` counts them; the
counts are in ``stats``. An exception in the consumer stops the thread and is stored in ``error`` (the
loop checks it every cycle and treats it as a fault, DESIGN.md); ``close`` re-raises nothing, it returns.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Protocol

from exort.telemetry.ring import FloatArray, RingReader


class Consumer(Protocol):
    """What a drain thread feeds: ``consume`` a (k, width) block, ``finish`` once at the end."""

    def consume(self, rows: FloatArray, dropped: int) -> None: ...

    def finish(self) -> None: ...


@dataclass(slots=True)
class DrainStats:
    """Counters of one drain thread.

    Attributes:
        rows: rows handed to the consumer.
        dropped: rows lost because the consumer fell more than the ring's capacity behind.
        ticks: wake-ups that found rows.
        busy_s: wall time spent in the consumer [s] (includes waiting for the GIL and the CPU).
        cpu_s: CPU time of this thread in the consumer [s].
        max_tick_s: the longest single consume call [s].
    """

    rows: int = 0
    dropped: int = 0
    ticks: int = 0
    busy_s: float = 0.0
    cpu_s: float = 0.0
    max_tick_s: float = 0.0

    def as_dict(self) -> dict[str, float | int]:
        return {
            "rows": self.rows, "dropped": self.dropped, "ticks": self.ticks,
            "busy_s": round(self.busy_s, 6), "cpu_s": round(self.cpu_s, 6), "max_tick_s": round(self.max_tick_s, 6),
        }


class DrainThread:
    """Drains ``reader`` into ``consumer`` at ``rate_hz`` in a daemon thread.

    Args:
        reader: this consumer's ring reader.
        consumer: receives every block, oldest first.
        rate_hz: wake-up rate [Hz] (10-20 Hz: large batches, little overhead).
        name: thread name.
    """

    def __init__(self, reader: RingReader, consumer: Consumer, *, rate_hz: float = 20.0, name: str = "") -> None:
        if not rate_hz > 0:
            raise ValueError(f"drain rate must be > 0 Hz, not {rate_hz}")
        self.reader = reader
        self.consumer = consumer
        self.period_s = 1.0 / rate_hz
        self.stats = DrainStats()
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name or f"drain-{reader.name}", daemon=True)
        self._finished = False

    def start(self) -> None:
        self._thread.start()

    def drain_once(self) -> int:
        """Drain what is there now into the consumer; returns the number of rows. (Thread-internal, and
        for tests that run without the thread.)"""
        rows, dropped = self.reader.drain()
        self.stats.dropped += dropped
        if rows.shape[0] == 0 and dropped == 0:
            return 0
        t0, c0 = time.perf_counter(), time.thread_time()
        self.consumer.consume(rows, dropped)
        dt = time.perf_counter() - t0
        self.stats.cpu_s += time.thread_time() - c0
        self.stats.busy_s += dt
        self.stats.max_tick_s = max(self.stats.max_tick_s, dt)
        self.stats.rows += rows.shape[0]
        self.stats.ticks += 1
        return int(rows.shape[0])

    def _run(self) -> None:
        try:
            next_wake = time.monotonic()
            while not self._stop.is_set():
                self.drain_once()
                next_wake += self.period_s
                delay = next_wake - time.monotonic()
                if delay < 0:  # fell behind: do not try to catch up with a burst of wake-ups
                    next_wake = time.monotonic()
                    delay = 0.0
                self._stop.wait(delay)
            self.drain_once()
        except BaseException as exc:  # stored and reported; the loop treats it as a fault
            self.error = exc

    def close(self) -> None:
        """Stop the thread after a last drain, then let the consumer finish. Idempotent."""
        if self._finished:
            return
        self._finished = True
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        elif self.error is None and self._thread.ident is None:
            try:  # never started (tests, or a run that ended before start): drain what is there
                self.drain_once()
            except Exception as exc:
                self.error = exc
        try:
            self.consumer.finish()
        except Exception as exc:
            if self.error is None:
                self.error = exc
