"""A ring consumer in a child process: it drains its reader out of the loop's process, and so off its GIL.

The consumer runs in a child process (``multiprocessing`` "spawn") that maps the loop's shared-memory ring
(``Ring.attach``) and drains its own reader there::

    worker = ChildDrain(ring, "record", TableWriter.factory(path, flush_s=1.0), rate_hz=20.0)
    worker.start()          # start-up: spawns the child, waits until its consumer is open (re-raises its error)
    loop.watch(worker)      # worker.error: the child's exception, or its death
    ... loop.run() ...
    worker.close()          # the child drains the rest, finishes, reports; never raises
    worker.summary          # the consumer's figures, with the reader's rows and dropped

A consumer that needs what only the loop's process has (the safety event log, the CAN driver's counters, a
dump request) gets a ``feed``: a quick callable that the parent calls every 1/``feed_hz`` s in its own thread
(and once more at ``close``); a result other than None goes to the consumer's ``message``, before the rows
drained next. With ``idle`` the child runs under ``SCHED_IDLE``: a waking loop preempts it at once, but on
saturated CPUs it falls behind and drops rows (counted). The reader starts, in the parent, from the oldest
row held, so no row pushed before the child started is lost. The parent keeps one thread per child, blocked
in ``Connection.recv`` (no GIL held), that stores the child's exception or death in ``error``; a parent that
exits without ``close`` (an exception) closes its children at exit. The child runs in a session of its own
(``setsid``): a kill of the loop's process group (a closed terminal) reaches the loop alone, and the child,
whose parent died, drains the ring, finishes its file, frees the ring's segment and exits, within
``ORPHAN_S`` or it is ended. It ignores SIGINT and SIGTERM (the parent turns them into a controlled stop).
Why child processes and ``SCHED_IDLE``: ``docs/design-notes.md`` (Telemetry).
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import multiprocessing.connection
import os
import pickle
import signal
import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

from exort.telemetry.ring import FloatArray, Ring, RingHandle, RingReader, SampleLayout
from exort.telemetry.segments import unlink_segment
from hal.errors import HalError

START_TIMEOUT_S = 60.0  # spawning and importing numpy takes about 0.3 s, much more on a loaded machine
CLOSE_TIMEOUT_S = 60.0
ORPHAN_S = 60  # an orphaned child drains, finishes and exits within this [s], or is ended


class ChildConsumer(Protocol):
    """What a child drains into: ``consume`` each block (oldest first), then ``finish`` once, also after a
    failure (it must release its resources then); ``finish`` returns the consumer's figures (JSON-ready).
    A consumer with a ``feed`` also has ``message(payload)``."""

    def consume(self, rows: FloatArray, dropped: int) -> None: ...

    def finish(self) -> dict[str, Any]: ...


#: builds the consumer in the child from the ring's layout (picklable: a module-level class or function,
#: or a ``functools.partial`` of one); an exception here fails ``ChildDrain.start``
Factory = Callable[[SampleLayout], ChildConsumer]


def _picklable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling (``OSError`` keeps its errno), else an ``HalError`` with its text."""
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        return HalError(f"{type(exc).__name__}: {exc}")
    return exc


def _idle_every_thread() -> None:
    """Put every thread of this process under ``SCHED_IDLE``; threads they start later inherit it."""
    for tid in os.listdir("/proc/self/task"):
        with contextlib.suppress(ProcessLookupError):  # a thread that has just ended
            os.sched_setscheduler(int(tid), os.SCHED_IDLE, os.sched_param(0))


def _parent_alive() -> bool:
    parent = multiprocessing.parent_process()
    return parent is not None and parent.is_alive()


def _end_orphan_in_time(orphan_s: int) -> None:
    """The child's thread: once the parent has died, give the child ``orphan_s`` to drain and finish, then
    end it (SIGALRM): an orphan never outlives its parent for long, even one blocked in a sink."""
    parent = multiprocessing.parent_process()
    if parent is not None:
        parent.join()
    signal.alarm(orphan_s)


def _child_main(conn: multiprocessing.connection.Connection, handle: RingHandle, name: str, cursor: int,
                factory: bytes, period_s: float, idle: bool, orphan_s: int) -> None:
    """The child: open the consumer, then drain every ``period_s`` until "close" or the parent's death.

    ``factory`` is pickled: unpickling it imports the consumer's modules (Rerun starts its threads at
    import), so it is unpickled only once every thread that exists (numpy's) is under the child's policy.
    """
    os.setsid()  # out of the loop's process group: a group kill (a closed terminal) ends only the loop's process
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    threading.Thread(target=_end_orphan_in_time, args=(orphan_s,), name="parent-watch", daemon=True).start()
    if idle:
        _idle_every_thread()
    reader = RingReader(Ring.attach(handle), name, cursor)
    try:
        consumer: ChildConsumer = pickle.loads(factory)(handle.layout)
    except BaseException as exc:
        conn.send(("error", _picklable(exc)))
        return
    startup_cpu = time.process_time()
    conn.send(("ready",))
    error: BaseException | None = None
    closing = orphan = False
    try:
        while not closing:
            try:
                pending = conn.poll(period_s)
                while pending and not closing:
                    msg = conn.recv()
                    if msg[0] == "close":
                        closing = True
                    else:
                        consumer.message(msg[1])  # type: ignore[attr-defined]
                        pending = conn.poll(0)
            except EOFError:  # the parent died: keep what the ring still holds
                closing = orphan = True
            rows, dropped = reader.drain()
            if rows.shape[0] or dropped:
                consumer.consume(rows, dropped)
    except BaseException as exc:  # reported at once: the loop treats it as a fault
        error = exc
        with contextlib.suppress(OSError):
            conn.send(("error", _picklable(exc)))
    figures: dict[str, Any] = {}
    try:
        figures = consumer.finish()
    except BaseException as exc:
        if error is None:
            with contextlib.suppress(OSError):
                conn.send(("error", _picklable(exc)))
    if orphan:
        if not _parent_alive():  # the owner cannot free the segment any more: its last users do
            unlink_segment(handle.name, tracked=False)
    else:
        with contextlib.suppress(OSError):
            conn.send(("closed", {
                **figures, "rows": reader.cursor - cursor - reader.dropped, "dropped": reader.dropped,
                "startup_cpu_s": round(startup_cpu, 6), "cpu_s": round(time.process_time() - startup_cpu, 6),
            }))


class ChildDrain:
    """Drains a reader of ``ring`` into ``factory``'s consumer in a child process (module docstring).

    Args:
        ring: the loop's ring (a reader called ``name`` is registered here, from the oldest row held).
        name: the reader's name (also the process's).
        factory: builds the consumer in the child.
        rate_hz: the child's drain rate [Hz].
        idle: run the child under ``SCHED_IDLE`` (module docstring): for heavy consumers whose drops are
            tolerable, never for the session record.
        feed: called in the parent every 1/``feed_hz`` s and at ``close``; a result other than None goes to
            the consumer's ``message`` (module docstring). None: no feed thread.
        feed_hz: the feed's rate [Hz].
        orphan_s: once its parent has died, the child is ended after this long [s], finished or not.

    Attributes:
        error: the child's (or the feed's) exception, or an ``HalError`` when the child died; None while
            all is well.
        summary: after ``close``: the consumer's figures plus ``rows`` (read from the ring), ``dropped``,
            ``startup_cpu_s`` (the child's CPU time until its consumer was open) and ``cpu_s`` (after) [s].
    """

    def __init__(
        self, ring: Ring, name: str, factory: Factory, *, rate_hz: float = 20.0, idle: bool = False,
        feed: Callable[[], Any] | None = None, feed_hz: float = 10.0, orphan_s: int = ORPHAN_S,
    ) -> None:
        if not (rate_hz > 0 and feed_hz > 0):
            raise ValueError(f"drain and feed rates must be > 0 Hz, not {rate_hz} and {feed_hz}")
        self.name = name
        self.error: BaseException | None = None
        self.summary: dict[str, Any] = {}
        self.ring = ring  # the segment lives (is not unlinked) while a child may still attach to it
        cursor = ring.reader(name).cursor
        ctx = multiprocessing.get_context("spawn")
        self._conn, self._child_conn = ctx.Pipe(duplex=True)
        self._process = ctx.Process(
            target=_child_main, name=f"exort-{name}", daemon=True,
            args=(self._child_conn, ring.handle, name, cursor, pickle.dumps(factory), 1.0 / rate_hz, idle,
                  orphan_s),
        )
        self._closed = threading.Event()  # the child's "closed" arrived, or its pipe ended
        self._watcher = threading.Thread(target=self._watch, name=f"{name}-watcher", daemon=True)
        self._feed = feed
        self._feed_period = 1.0 / feed_hz
        self._stop_feed = threading.Event()
        self._feeder = threading.Thread(target=self._feed_loop, name=f"{name}-feed", daemon=True)
        self._started = False
        self._lock = threading.Lock()  # close() once
        self._send_lock = threading.Lock()  # the feeder and close() both send

    def start(self) -> None:
        """Spawn the child and wait until its consumer is open.

        Raises:
            Exception: the consumer's own exception when it could not be built (a file that cannot be opened).
            HalError: the child did not start in time or died.
        """
        self._process.start()
        self._started = True
        atexit.register(self.close)  # a parent that exits without close (an exception) still lets it finish
        self._child_conn.close()
        if not self._conn.poll(START_TIMEOUT_S):
            self._process.kill()
            raise HalError(f"the {self.name} process did not start within {START_TIMEOUT_S:g} s")
        try:
            msg = self._conn.recv()
        except EOFError:
            self._process.join(5.0)
            msg = ("error", HalError(f"the {self.name} process exited (code {self._process.exitcode})"))
        if msg[0] != "ready":
            self._process.join(5.0)
            self._closed.set()
            raise msg[1]
        self._watcher.start()
        if self._feed is not None:
            self._feeder.start()

    def _send(self, msg: tuple[Any, ...]) -> None:
        """Send to the child; a child that is gone is the watcher's to report."""
        with self._send_lock, contextlib.suppress(OSError):
            self._conn.send(msg)

    def _feed_once(self) -> None:
        assert self._feed is not None
        payload = self._feed()
        if payload is not None:
            self._send(("msg", payload))

    def _feed_loop(self) -> None:
        """The parent's feed thread: ``feed`` every period until ``close``."""
        try:
            while not self._stop_feed.wait(self._feed_period):
                self._feed_once()
        except BaseException as exc:  # stored for the loop, which faults
            if self.error is None:
                self.error = exc

    def _watch(self) -> None:
        """The parent's thread: blocked in ``recv`` (no GIL) until the child reports or its pipe ends."""
        try:
            while True:
                msg = self._conn.recv()
                if msg[0] == "error":
                    if self.error is None:
                        self.error = msg[1]
                elif msg[0] == "closed":
                    self.summary.update(msg[1])
                    return
        except (EOFError, OSError):
            if self.error is None:
                self.error = HalError(f"the {self.name} process died (exit code {self._process.exitcode})")
        finally:
            self._closed.set()

    @property
    def pid(self) -> int | None:
        """The child's process id (None before ``start``)."""
        return self._process.pid

    def close(self) -> None:
        """Let the child drain the rest and finish, wait for its report, reap it. Idempotent; never raises:
        a failure is in ``error``."""
        with self._lock:
            if not self._started:
                return
            self._started = False
        atexit.unregister(self.close)
        if self._feeder.is_alive():
            self._stop_feed.set()
            self._feeder.join()
            try:
                self._feed_once()  # what the last period brought
            except Exception as exc:
                if self.error is None:
                    self.error = exc
        self._send(("close",))
        if not self._closed.wait(CLOSE_TIMEOUT_S) and self.error is None:
            self.error = HalError(f"the {self.name} process did not finish within {CLOSE_TIMEOUT_S:g} s")
        self._process.join(5.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()
        self._conn.close()


class ChildBacked:
    """Base of a consumer that runs in a ``ChildDrain`` (the session record, the Rerun writer, the flight
    recorder): the loop watches its ``error``, tests signal its ``pid``. Subclasses set ``child``."""

    child: ChildDrain

    @property
    def error(self) -> BaseException | None:
        """The child's exception or its death, or None (the loop checks it every cycle)."""
        return self.child.error

    @property
    def pid(self) -> int | None:
        """The child process's id (None before ``start``)."""
        return self.child.pid
