"""The local command socket of a running session: ``exort ctl pause|resume|stop|estop|reset|end|status``.

A Unix domain stream socket only, in a directory of mode 0700 owned by the user (created, never its
parents; a wider or foreign one is refused, not "fixed"), the socket 0600, a peer of another uid
(``SO_PEERCRED``) refused; ``$XDG_RUNTIME_DIR/exort/ctl.sock`` or ``/tmp/exort-<uid>/ctl.sock``. A
client sends one line and reads one JSON line (``{"ok": true, "command": "estop", "before": "RUNNING",
"after": "ESTOP", ...}``; ``{"ok": false, "dropped": true, "reason": ...}`` when it is dropped).

One thread serves every client at once (``selectors``); the control loop never waits on it. It queues
``estop``, ``stop``, ``pause`` and ``resume`` on ``SafetySupervisor.request`` (applied at the start of
the loop's next cycle), estop then stop before any other command of the same wake-up; ``reset``, ``end``
and ``status`` call out to the session (the CAN drives' fault reset sleeps) and run in a worker thread.
A client is dropped when its line is not printable ASCII, exceeds ``MAX_LINE_BYTES``, is incomplete
after ``IDLE_TIMEOUT_S``, or when ``MAX_CLIENTS`` are connected and it is the oldest still sending. A
failure of the server is stored in the supervisor's ``BackgroundFaults`` (a fault). ``stop`` holds the
arm (HOLD, until ``resume``); ``end`` ends the session as Ctrl-C does. Given the loop's ``cycle``, a queued
command's cause names the cycle of its arrival (the event log then shows its latency in cycles).
Client: ``exort.operator_io.control_client``.
"""

from __future__ import annotations

import collections
import contextlib
import json
import os
import queue
import selectors
import socket
import stat
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exort.operator_io.session_controls import SessionControls
from exort.operator_io.socket_path import default_socket_path, secure_directory
from hal.errors import HalError
from safety.state import Event, Request, RunTransition

#: the commands that are run-state events, and the others: ``end`` (end the session) and ``status``
EVENTS: dict[str, Event] = {e.value: e for e in (Event.PAUSE, Event.RESUME, Event.STOP, Event.ESTOP, Event.RESET)}
COMMANDS: tuple[str, ...] = (*EVENTS, "end", "status")
#: the stop cause an ``end`` gives the session (its summary's outcome says "stopped: <cause>")
END_CAUSE = "operator stop (exort ctl end)"
#: the cause of a run-state command from the socket (the event log's ``cause``, the latched causes)
CAUSE = "exort ctl"
#: ... with the loop's cycle when its line was read (``ControlServer(cycle=...)``)
ARRIVED = "{cause} (arrived in cycle {cycle})"
#: how long a reply waits for the loop to take the request [s]
REPLY_TIMEOUT_S = 2.0
#: queued by the server's thread itself, in this order before any other command of the same wake-up
URGENT: tuple[str, ...] = ("estop", "stop")
#: the commands the server's thread queues on the supervisor itself (a queue append: it never blocks)
DIRECT: frozenset[str] = frozenset({"estop", "stop", "pause", "resume"})
#: the longest command line a client may send [bytes]
MAX_LINE_BYTES = 256
#: clients connected at once; one more drops the oldest still sending its line
MAX_CLIENTS = 128
#: a client that sends no complete line (or does not read its reply) within this is dropped [s]
IDLE_TIMEOUT_S = 5.0
#: connections the kernel queues before the server accepts them
BACKLOG = 128
_POLL_S = 0.01  # the server's wake-up interval while a request waits for the loop [s]
_IDLE_WAKE_S = 0.5  # ... otherwise (to see close) [s]


def _peer_uid(conn: socket.socket) -> int:
    creds = conn.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    _pid, uid, _gid = struct.unpack("3i", creds)
    return int(uid)


@dataclass(eq=False)
class _Client:
    """One connection: reading its line, then waiting for its reply, then writing it."""

    sock: socket.socket
    seq: int  # connection order
    deadline: float  # monotonic [s]: dropped (reading), closed (writing), refused (request not taken)
    inbuf: bytearray = field(default_factory=bytearray)
    command: str | None = None  # the complete line, once read
    request: Request | None = None  # a DIRECT command queued on the supervisor
    out: bytes = b""  # the reply still to send
    watched: int = 0  # the selector events registered
    closed: bool = False


class ControlServer:
    """Serves the command socket for one supervisor. ``start`` / ``close`` (also as a context manager).

    Args:
        supervisor: the session's supervisor.
        path: the socket path (default ``default_socket_path()``).
        status: extra fields for ``status`` (e.g. the session's time and exercise); called off the loop.
        create_directory: create the socket's directory (mode 0700) if missing, never its parents; False
            for a path the user gave, whose directory must exist (see ``check_socket_path``).
        end: ends the session with a controlled stop, given the cause (``ControlLoop.request_stop``); None:
            ``end`` is refused.
        max_clients: clients connected at once (``MAX_CLIENTS``).
        idle_timeout_s: time a client has to send its line and to read its reply (``IDLE_TIMEOUT_S``).
        cycle: the loop's current cycle (any thread); given, a run-state command's cause names the cycle in
            which it was taken from the socket (``ARRIVED``), so the event log shows its latency in cycles.
    """

    def __init__(
        self, supervisor: SessionControls, path: Path | None = None,
        status: Callable[[], dict[str, Any]] | None = None, create_directory: bool = True,
        end: Callable[[str], None] | None = None, *, max_clients: int = MAX_CLIENTS,
        idle_timeout_s: float = IDLE_TIMEOUT_S, cycle: Callable[[], int] | None = None,
    ) -> None:
        self.supervisor = supervisor
        self.path = path or default_socket_path()
        self.status_extra = status
        self.end = end
        self.create_directory = create_directory
        self.max_clients = max_clients
        self.idle_timeout_s = idle_timeout_s
        self.cycle = cycle
        self._sock: socket.socket | None = None
        self._selector: selectors.BaseSelector | None = None
        self._wake_r: socket.socket | None = None  # the worker and close() wake the server's thread through it
        self._wake_w: socket.socket | None = None
        self._clients: set[_Client] = set()
        self._seq = 0
        self._jobs: queue.Queue[_Client | None] = queue.Queue()
        self._done: collections.deque[tuple[_Client, dict[str, Any]]] = collections.deque()
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()

    def start(self, thread: bool = True) -> None:
        """Bind the socket (refusing if another session serves it), start the worker and, with ``thread``,
        the server thread (else the caller drives ``serve_once``)."""
        secure_directory(self.path.parent, create=self.create_directory)
        if self.path.exists() or self.path.is_symlink():
            if not stat.S_ISSOCK(self.path.lstat().st_mode):  # never remove a file that is not a socket
                raise HalError(f"control socket {self.path} exists and is not a socket")
            if _is_served(self.path):
                raise HalError(f"another exort session is already serving {self.path}")
            self.path.unlink()  # stale, from a session that died
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        old = os.umask(0o177)  # the socket is created 0600: no window with wider permissions
        try:
            sock.bind(str(self.path))
        finally:
            os.umask(old)
        os.chmod(self.path, 0o600)
        sock.listen(BACKLOG)
        self._sock = sock
        self._wake_r, self._wake_w = socket.socketpair()
        self._selector = selectors.DefaultSelector()
        for s, name in ((sock, "listen"), (self._wake_r, "wake")):
            s.setblocking(False)
            self._selector.register(s, selectors.EVENT_READ, name)
        self._wake_w.setblocking(False)
        self._stop.clear()
        targets = [(self._work, "exort-ctl-worker")] + ([(self._serve, "exort-ctl")] if thread else [])
        self._threads = [threading.Thread(target=t, name=name, daemon=True) for t, name in targets]
        for t in self._threads:
            t.start()

    def close(self) -> None:
        """Stop serving, close every client and remove the socket file. Idempotent."""
        self._stop.set()
        self._jobs.put(None)
        self._wake()
        for t in self._threads:
            t.join(timeout=REPLY_TIMEOUT_S + 1.0)
        self._threads = []
        for client in list(self._clients):
            self._close_client(client)
        if self._selector is not None:
            self._selector.close()
            self._selector = None
        if self._sock is not None:
            self._sock.close()
            self._sock = None
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()
        for s in (self._wake_r, self._wake_w):
            if s is not None:
                s.close()
        self._wake_r = self._wake_w = None

    def __enter__(self) -> ControlServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def busy(self) -> bool:
        """A client's command is read and its reply not yet sent."""
        return any(c.command is not None for c in self._clients)

    # ---- the server's thread ------------------------------------------------------------------------------
    def _serve(self) -> None:
        try:
            while not self._stop.is_set():
                self.serve_once(_IDLE_WAKE_S)
        except Exception as exc:  # any failure of this thread is a fault of the session
            if not self._stop.is_set():
                self.supervisor.background.store("control socket", exc)

    def serve_once(self, timeout: float) -> None:
        """One wake-up: wait (at most ``timeout``) for sockets, read every ready one, queue the commands
        read (``URGENT`` first), send the replies that are ready, drop the clients past their deadline."""
        assert self._selector is not None, "start() first"
        now = time.monotonic()
        wait = min([timeout, *(c.deadline - now for c in self._clients)])
        if any(c.request is not None for c in self._clients):
            wait = min(wait, _POLL_S)
        lines: list[_Client] = []
        for key, mask in self._selector.select(max(wait, 0.0)):
            if key.data == "listen":
                self._accept(lines)
            elif key.data == "wake":
                with contextlib.suppress(OSError):
                    key.fileobj.recv(4096)  # type: ignore[union-attr]
            elif mask & selectors.EVENT_READ:
                self._read(key.data, lines)
            elif mask & selectors.EVENT_WRITE:
                self._flush(key.data)
        for client in sorted(lines, key=_priority):
            self._dispatch(client)
        while self._done:
            client, reply = self._done.popleft()
            self._reply(client, reply)
        self._expire(time.monotonic())

    def _accept(self, lines: list[_Client]) -> None:
        assert self._sock is not None
        while True:
            try:
                conn, _ = self._sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # out of file descriptors: make room for the next wake-up
                self._make_room()
                return
            conn.setblocking(False)
            self._seq += 1
            client = _Client(conn, self._seq, time.monotonic() + self.idle_timeout_s)
            if _peer_uid(conn) != os.getuid():
                self._reply(client, {"ok": False, "reason": "refused: the client runs as another user"})
                continue
            if len(self._clients) >= self.max_clients and not self._make_room():
                self._drop(client, f"server full: {len(self._clients)} clients are waiting for replies")
                continue
            self._clients.add(client)
            self._watch(client, selectors.EVENT_READ)
            self._read(client, lines)  # the line is often there already

    def _make_room(self) -> bool:
        """Drop the oldest client still sending its line; False when every client has sent one."""
        reading = [c for c in self._clients if c.command is None and not c.out]
        if not reading:
            return False
        oldest = min(reading, key=lambda c: c.seq)
        self._drop(oldest, f"server full: too many clients connected (at most {self.max_clients}); this one "
                           "had sent no complete command")
        return True

    def _read(self, client: _Client, lines: list[_Client]) -> None:
        try:
            chunk = client.sock.recv(4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._close_client(client)
            return
        client.inbuf += chunk
        line, newline, _rest = client.inbuf.partition(b"\n")
        if not newline and chunk and len(client.inbuf) <= MAX_LINE_BYTES:
            return  # more to come
        if not newline and not line.strip():
            self._close_client(client)  # closed without a command (e.g. a probe of _is_served)
            return
        if len(line) > MAX_LINE_BYTES:
            self._drop(client, f"the command line is longer than {MAX_LINE_BYTES} bytes")
            return
        command = _parse(bytes(line))
        if command is None:
            self._drop(client, f"not a command: {bytes(line[:40])!r} (one line of printable ASCII)")
            return
        client.command = command  # anything after the line is not read
        self._watch(client, 0)
        lines.append(client)

    def _dispatch(self, client: _Client) -> None:
        command = client.command
        assert command is not None
        if command in DIRECT:
            client.request = self.supervisor.request(EVENTS[command], "ctl", self._cause())
            client.deadline = time.monotonic() + REPLY_TIMEOUT_S
        else:
            client.deadline = float("inf")  # the worker always answers
            self._jobs.put(client)

    def _expire(self, now: float) -> None:
        for client in list(self._clients):
            req = client.request
            if req is not None and req.result is not None:
                self._reply(client, _transition_reply(client.command or "", req.result, self.supervisor))
            elif now < client.deadline:
                continue
            elif req is not None:
                self._reply(client, _not_taken(client.command or "", self.supervisor))
            elif client.out:
                self._close_client(client)  # it does not read its reply
            else:
                self._drop(client, f"timed out: no complete command within {self.idle_timeout_s:g} s")

    # ---- replies ----------------------------------------------------------------------------------------
    def _drop(self, client: _Client, reason: str) -> None:
        self._reply(client, {"ok": False, "dropped": True, "reason": reason})

    def _reply(self, client: _Client, reply: dict[str, Any]) -> None:
        if client.closed:
            return
        client.request = None
        client.out = (json.dumps(reply) + "\n").encode()
        client.deadline = time.monotonic() + self.idle_timeout_s
        self._flush(client)

    def _flush(self, client: _Client) -> None:
        try:
            sent = client.sock.send(client.out)
        except (BlockingIOError, InterruptedError):
            sent = 0
        except OSError:
            self._close_client(client)
            return
        client.out = client.out[sent:]
        if client.out:
            self._clients.add(client)
            self._watch(client, selectors.EVENT_WRITE)
        else:
            self._close_client(client)

    def _watch(self, client: _Client, events: int) -> None:
        assert self._selector is not None
        if events != client.watched:
            if client.watched:
                self._selector.unregister(client.sock)
            if events:
                self._selector.register(client.sock, events, client)
            client.watched = events

    def _close_client(self, client: _Client) -> None:
        if client.closed:
            return
        self._watch(client, 0)
        client.sock.close()
        client.closed = True
        self._clients.discard(client)

    def _wake(self) -> None:
        with contextlib.suppress(OSError, AttributeError):  # AttributeError: closed (None)
            self._wake_w.send(b"\0")  # type: ignore[union-attr]

    def _cause(self) -> str:
        """The cause a run-state command gives the supervisor: ``CAUSE``, with its arrival cycle if known."""
        return CAUSE if self.cycle is None else ARRIVED.format(cause=CAUSE, cycle=self.cycle())

    # ---- the worker ---------------------------------------------------------------------------------------
    def _work(self) -> None:
        while (client := self._jobs.get()) is not None:
            try:
                reply = self.execute(client.command or "")
            except Exception as exc:  # a failure of a session callback is a fault of the session
                self.supervisor.background.store("control socket", exc)
                reply = {"ok": False, "command": client.command, "reason": f"the command failed: {exc!r}"}
            self._done.append((client, reply))
            self._wake()

    def execute(self, command: str) -> dict[str, Any]:
        """Run one command and build its reply (off the loop; waits for the loop up to ``REPLY_TIMEOUT_S``)."""
        if command not in COMMANDS:
            return {"ok": False, "command": command,
                    "reason": f"unknown command {command!r}; commands: {', '.join(COMMANDS)}"}
        if command == "status":
            status = self.supervisor.status()
            if self.status_extra is not None:
                status.update(self.status_extra())
            return {"ok": True, "command": command, "status": status}
        state = str(self.supervisor.state)
        if command == "end":
            if self.end is None:
                return {"ok": False, "command": command, "state": state, "reason": "this session cannot be ended here"}
            self.end(END_CAUSE)  # a controlled stop, the hold, then the run exits
            return {"ok": True, "command": command, "before": state, "after": "ending", "reason": "", "state": state}
        result = self.supervisor.request(EVENTS[command], "ctl", self._cause()).wait(REPLY_TIMEOUT_S)
        return _not_taken(command, self.supervisor) if result is None else \
            _transition_reply(command, result, self.supervisor)


def _priority(client: _Client) -> int:
    return URGENT.index(client.command) if client.command in URGENT else len(URGENT)


def _parse(line: bytes) -> str | None:
    """The command of one line, or None when it is not printable ASCII."""
    text = line.decode("ascii", "replace").strip()  # a byte that is not ASCII becomes U+FFFD: refused
    return text if text.isascii() and text.isprintable() else None


def _transition_reply(command: str, result: RunTransition, supervisor: SessionControls) -> dict[str, Any]:
    return {"ok": result.accepted, "command": command, "before": str(result.before), "after": str(result.after),
            "reason": result.reason, "state": str(supervisor.state)}


def _not_taken(command: str, supervisor: SessionControls) -> dict[str, Any]:
    return {"ok": False, "command": command, "state": str(supervisor.state),
            "reason": f"the control loop did not take the request within {REPLY_TIMEOUT_S:g} s"}


def _is_served(path: Path) -> bool:
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    probe.settimeout(0.5)
    try:
        probe.connect(str(path))
    except OSError:
        return False
    finally:
        probe.close()
    return True
