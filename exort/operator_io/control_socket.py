"""The local command socket of a running session: ``exort ctl pause|resume|stop|estop|reset|end|status``.

A Unix domain stream socket only (no TCP, nothing leaves the machine), in a directory of mode 0700
owned by the user, the socket itself mode 0600; a connecting peer whose uid differs (``SO_PEERCRED``)
is refused. Default path: ``$XDG_RUNTIME_DIR/exort/ctl.sock``, else ``/tmp/exort-<uid>/ctl.sock``, whose
directory is created (0700; never its parents). A directory that exists with wider permissions or another
owner is refused, not "fixed"; so is a path taken by a file that is not a socket (it is never removed).

Protocol: the client sends one line (the command) and reads one JSON line back::

    {"ok": true, "command": "estop", "before": "RUNNING", "after": "ESTOP", "reason": "", "state": "ESTOP"}
    {"ok": false, "command": "reset", ..., "reason": "cause persists: estop: the e-stop input is still pressed"}
    {"ok": true, "command": "status", "status": {...}}

Requests go through ``SafetySupervisor.request`` (a queue the control loop drains every cycle), so an
e-stop takes effect at the start of the next cycle. ``stop`` brings the arm to a held rest (HOLD), from
which ``resume`` continues the session; ``end`` ends the session as Ctrl-C does (a category-2 stop, the
hold, then the run exits), through the ``end`` callback the session gives. The server runs in a background thread; an
unexpected failure of that thread is stored in the supervisor's ``BackgroundFaults`` (a fault).
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import stat
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

from exort.operator_io.service_thread import ServiceThread
from hal.errors import ConfigError, ExortError
from safety.state import Event
from safety.supervisor import SafetySupervisor

#: the commands that are run-state events, and the others: ``end`` (end the session) and ``status``
EVENTS: dict[str, Event] = {
    "pause": Event.PAUSE,
    "resume": Event.RESUME,
    "stop": Event.STOP,
    "estop": Event.ESTOP,
    "reset": Event.RESET,
}
COMMANDS: tuple[str, ...] = (*EVENTS, "end", "status")
#: the stop cause an ``end`` gives the session (its summary's outcome says "stopped: <cause>")
END_CAUSE = "operator stop (exort ctl end)"
REPLY_TIMEOUT_S = 2.0
_SUN_PATH_MAX = 108  # bytes of sockaddr_un.sun_path on Linux, the terminating NUL included


def default_socket_path() -> Path:
    """``$XDG_RUNTIME_DIR/exort/ctl.sock`` when that directory exists, else ``/tmp/exort-<uid>/ctl.sock``."""
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    base = Path(runtime) / "exort" if runtime and Path(runtime).is_dir() else Path(f"/tmp/exort-{os.getuid()}")
    return base / "ctl.sock"


def secure_directory(directory: Path, create: bool = True) -> None:
    """Create ``directory`` with mode 0700 (``create``; never its parents), or check that it is ours and
    not open to others."""
    if create:
        try:
            directory.mkdir(mode=0o700, parents=False, exist_ok=True)
        except FileNotFoundError:
            raise ExortError(f"control socket directory {directory}: {directory.parent} does not exist") from None
    elif not os.path.lexists(directory):
        raise ExortError(f"control socket directory {directory} does not exist (it is not created for a given path)")
    st = directory.lstat()
    if not stat.S_ISDIR(st.st_mode):
        raise ExortError(f"control socket directory {directory} is not a directory")
    if st.st_uid != os.getuid():
        raise ExortError(f"control socket directory {directory} belongs to uid {st.st_uid}, not to you")
    if st.st_mode & 0o077:
        raise ExortError(
            f"control socket directory {directory} has mode {stat.S_IMODE(st.st_mode):04o}; it must be 0700 "
            f"(chmod 700 {directory})"
        )


def check_socket_path(path: Path, label: str = "control socket") -> None:
    """Refuse, before a session starts, a socket path that ``ControlServer(path, create_directory=False)``
    could not serve: too long for a Unix socket, its folder missing (it is not created), not a directory, not
    ours or open to others, or the path taken by something that is not a socket.

    Raises:
        ConfigError: names ``label`` (e.g. the CLI option) and the path.
    """
    limit = _SUN_PATH_MAX - 1
    if len(os.fsencode(path)) > limit:
        raise ConfigError(f"{label} {path}: {len(os.fsencode(path))} bytes is longer than a Unix socket path "
                          f"may be ({limit} bytes)")
    folder = path.parent
    if not folder.is_dir():
        what = "is not a folder" if os.path.lexists(folder) else "does not exist (it is not created)"
        raise ConfigError(f"{label} {path}: folder {folder} {what}")
    if os.path.lexists(path) and not stat.S_ISSOCK(path.lstat().st_mode):
        raise ConfigError(f"{label} {path}: exists and is not a socket")
    try:
        secure_directory(folder, create=False)
    except ExortError as exc:
        raise ConfigError(f"{label} {path}: {exc}") from None


def _peer_uid(conn: socket.socket) -> int:
    creds = conn.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    _pid, uid, _gid = struct.unpack("3i", creds)
    return int(uid)


class ControlServer:
    """Serves the command socket for one supervisor. ``start`` / ``close`` (also as a context manager).

    Args:
        supervisor: the session's supervisor.
        path: the socket path (default ``default_socket_path()``).
        status: extra fields for ``status`` (e.g. the session's time and exercise); called off the loop.
        end: ends the session with a controlled stop, given the cause (``ControlLoop.request_stop``); None:
            ``end`` is refused.
        create_directory: create the socket's directory (mode 0700) if missing, never its parents; False
            for a path the user gave, whose directory must exist (see ``check_socket_path``).
    """

    def __init__(
        self, supervisor: SafetySupervisor, path: Path | None = None,
        status: Callable[[], dict[str, Any]] | None = None, create_directory: bool = True,
        end: Callable[[str], None] | None = None,
    ) -> None:
        self.supervisor = supervisor
        self.path = path or default_socket_path()
        self.status_extra = status
        self.end = end
        self.create_directory = create_directory
        self._sock: socket.socket | None = None
        self._worker = ServiceThread("exort-ctl")

    def start(self) -> None:
        """Bind the socket (refusing if another session serves it) and start the server thread."""
        secure_directory(self.path.parent, create=self.create_directory)
        if self.path.exists() or self.path.is_symlink():
            if not stat.S_ISSOCK(self.path.lstat().st_mode):  # never remove a file that is not a socket
                raise ExortError(f"control socket {self.path} exists and is not a socket")
            if _is_served(self.path):
                raise ExortError(f"another exort session is already serving {self.path}")
            self.path.unlink()  # stale, from a session that died
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        old = os.umask(0o177)  # the socket is created 0600: no window with wider permissions
        try:
            sock.bind(str(self.path))
        finally:
            os.umask(old)
        os.chmod(self.path, 0o600)
        sock.listen(4)
        sock.settimeout(0.2)
        self._sock = sock
        self._worker.start(self._serve)

    def close(self) -> None:
        """Stop serving and remove the socket file. Idempotent."""
        self._worker.halt(timeout_s=2.0)
        if self._sock is not None:
            self._sock.close()
            self._sock = None
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()

    def __enter__(self) -> ControlServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- server thread ------------------------------------------------------------------------------------
    def _serve(self) -> None:
        sock = self._sock
        assert sock is not None
        try:
            while not self._worker.stop.is_set():
                try:
                    conn, _ = sock.accept()
                except TimeoutError:
                    continue
                with conn:
                    self._handle(conn)
        except OSError as exc:
            if not self._worker.stop.is_set():
                self.supervisor.background.store("control socket", exc)
        except Exception as exc:  # any other failure of this thread is a fault of the session
            self.supervisor.background.store("control socket", exc)

    def _handle(self, conn: socket.socket) -> None:
        conn.settimeout(REPLY_TIMEOUT_S)
        try:
            if _peer_uid(conn) != os.getuid():
                _send(conn, {"ok": False, "reason": "refused: the client runs as another user"})
                return
            data = b""
            while b"\n" not in data and len(data) < 256:
                chunk = conn.recv(256)
                if not chunk:
                    break
                data += chunk
        except (TimeoutError, OSError):
            return
        _send(conn, self.execute(data.decode("utf-8", "replace").strip()))

    def execute(self, command: str) -> dict[str, Any]:
        """Run one command and build its reply (server thread; waits for the loop up to 2 s)."""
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
        event = EVENTS[command]
        result = self.supervisor.request(event, "ctl", "exort ctl").wait(REPLY_TIMEOUT_S)
        if result is None:
            return {"ok": False, "command": command, "state": str(self.supervisor.state),
                    "reason": f"the control loop did not take the request within {REPLY_TIMEOUT_S:g} s"}
        return {"ok": result.accepted, "command": command, "before": str(result.before), "after": str(result.after),
                "reason": result.reason, "state": str(self.supervisor.state)}


def _send(conn: socket.socket, reply: dict[str, Any]) -> None:
    with contextlib.suppress(OSError):
        conn.sendall((json.dumps(reply) + "\n").encode())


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


def send_command(command: str, path: Path | None = None, timeout: float = REPLY_TIMEOUT_S + 1.0) -> dict[str, Any]:
    """Send one command to a running session and return its JSON reply.

    Raises:
        ExortError: no session serves the socket, or it did not answer.
    """
    p = path or default_socket_path()
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout)
    try:
        sock.connect(str(p))
        sock.sendall((command + "\n").encode())
        data = b""
        while not data.endswith(b"\n"):
            chunk = sock.recv(65536)
            if not chunk:
                break
            data += chunk
    except (FileNotFoundError, ConnectionRefusedError):
        raise ExortError(f"no running exort session at {p} (start one with exort run)") from None
    except TimeoutError:
        raise ExortError(f"the session at {p} did not answer within {timeout:g} s") from None
    finally:
        sock.close()
    try:
        reply: dict[str, Any] = json.loads(data.decode())
    except json.JSONDecodeError:
        raise ExortError(f"the session at {p} sent an unreadable reply: {data[:200]!r}") from None
    return reply
