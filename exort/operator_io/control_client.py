"""The control socket's client: one command to a running session, its JSON reply, or one line saying why not.

``send_command`` connects to the session's owner-only Unix socket (``exort.operator_io.control_socket``),
sends one line and reads one JSON line back. A failure to reach or hear the session is one ``HalError``
line (``connect_error``): no socket at the path (no session running, or the wrong path), permission
denied, connection refused (a socket left by a session that ended), server full (its connection queue
stayed full for the timeout), timed out, or the session dropped the request. Used by ``exort ctl`` and
the tests; never in the control cycle. Times in s.
"""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path
from typing import Any

from exort.operator_io.socket_path import default_socket_path
from hal.errors import HalError

#: the largest reply read [bytes]
MAX_REPLY_BYTES = 1 << 20
#: how long the client waits for the session [s]: its REPLY_TIMEOUT_S (2 s) for the loop, and a margin
TIMEOUT_S = 3.0



def connect_error(path: Path, exc: OSError, timeout: float) -> str:
    """The one line ``send_command`` gives for a failure to reach or hear the session at ``path``."""
    if isinstance(exc, FileNotFoundError):
        return f"no running exort session at {path}: no socket there (start one with exort run, or pass its --socket)"
    if isinstance(exc, PermissionError):
        return f"cannot connect to {path}: permission denied (the socket or its folder belongs to another user)"
    if isinstance(exc, ConnectionRefusedError):
        return f"no running exort session at {path}: connection refused (a socket left by a session that ended)"
    if isinstance(exc, BlockingIOError):
        return f"the session at {path} is not accepting connections: server full for {timeout:g} s"
    if isinstance(exc, TimeoutError):
        return f"the session at {path} did not answer within {timeout:g} s (timed out)"
    if isinstance(exc, (ConnectionResetError, BrokenPipeError)):
        return f"the session at {path} closed the connection before answering"
    return f"cannot connect to {path}: {exc.strerror or exc}"


def _connect(sock: socket.socket, path: Path, timeout: float) -> None:
    """Connect, retrying while the server's queue is full (``BlockingIOError``) for up to ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            sock.connect(str(path))
            return
        except BlockingIOError:
            if time.monotonic() >= deadline:
                raise
            time.sleep(min(0.02, timeout))


def send_command(command: str, path: Path | None = None, timeout: float = TIMEOUT_S) -> dict[str, Any]:
    """Send one command to a running session and return its JSON reply.

    Raises:
        HalError: no session serves the socket, it dropped the request or did not answer (one line).
    """
    p = path or default_socket_path()
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout)
    data = b""
    try:
        _connect(sock, p, timeout)
        sock.sendall((command + "\n").encode())
        while not data.endswith(b"\n") and len(data) < MAX_REPLY_BYTES:
            chunk = sock.recv(65536)
            if not chunk:
                break
            data += chunk
    except OSError as exc:
        raise HalError(connect_error(p, exc, timeout)) from None
    finally:
        sock.close()
    if not data:
        raise HalError(f"the session at {p} closed the connection without an answer")
    try:
        reply: dict[str, Any] = json.loads(data.decode())
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise HalError(f"the session at {p} sent an unreadable reply: {data[:200]!r}") from None
    if reply.get("dropped"):
        raise HalError(f"the session at {p} dropped the request: {reply.get('reason')}")
    return reply
