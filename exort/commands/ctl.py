"""``exort ctl pause|resume|stop|estop|reset|end|status``: command a running session from another terminal.

``stop`` brings the arm to a held rest, from which ``resume`` continues; ``end`` ends the session (a
category-2 stop, the hold, then the run exits, as Ctrl-C in its terminal). It talks to the session's
Unix domain socket (owner-only; see ``exort.operator_io.control_socket``): ``send_command`` connects,
sends one line and reads one JSON line back. Exit status: 0 when the request was accepted, 1 when the
session refused it (the reason is printed, e.g. a reset while a cause persists), 2 when no session
answers, with one line saying why (``connect_error``): no socket at the path (no session running, or
the wrong ``--socket``), permission denied, connection refused (a socket left by a session that
ended), server full (its connection queue stayed full for ``--timeout``), timed out, or the session
dropped the request (e.g. too many clients connected).
"""

from __future__ import annotations

import argparse
import json
import socket
import time
from pathlib import Path
from typing import Any

from hal.errors import ExortError

#: the largest reply read [bytes]
MAX_REPLY_BYTES = 1 << 20
#: how long the client waits for the session [s]: its REPLY_TIMEOUT_S (2 s) for the loop, and a margin
TIMEOUT_S = 3.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    from exort.operator_io.control_socket import COMMANDS

    p.add_argument("request", choices=COMMANDS, help="what to ask the running session")
    p.add_argument("--socket", type=Path, default=None,
                   help="control socket (default: $XDG_RUNTIME_DIR/exort/ctl.sock or /tmp/exort-<uid>/ctl.sock)")
    p.add_argument("--json", action="store_true", help="print the raw JSON reply")
    p.add_argument("--timeout", type=float, default=TIMEOUT_S, metavar="S",
                   help="give up when the session has not answered within S seconds (default %(default)g)")


def run(args: argparse.Namespace) -> int:
    reply = send_command(args.request, args.socket, timeout=args.timeout)
    if args.json:
        print(json.dumps(reply, indent=2))
    elif args.request == "status" and reply.get("ok"):
        status = reply["status"]
        print(f"state {status['state']} (cycle {status['cycle']}, action {status['action']})")
        for key in ("latched_causes", "persisting"):
            if status.get(key):
                print(f"{key.replace('_', ' ')}: " + "; ".join(status[key]))
        extra = {k: v for k, v in status.items() if k not in {"state", "cycle", "action", "latched_causes",
                                                              "persisting", "thermal_fraction"}}
        if extra:
            print(", ".join(f"{k} {v}" for k, v in extra.items()))
    elif reply.get("ok"):
        print(f"{args.request}: {reply.get('before')} -> {reply.get('after')}")
    else:
        print(f"{args.request} refused: {reply.get('reason')}")
    return 0 if reply.get("ok") else 1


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
        ExortError: no session serves the socket, it dropped the request or did not answer (one line).
    """
    from exort.operator_io.control_socket import default_socket_path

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
        raise ExortError(connect_error(p, exc, timeout)) from None
    finally:
        sock.close()
    if not data:
        raise ExortError(f"the session at {p} closed the connection without an answer")
    try:
        reply: dict[str, Any] = json.loads(data.decode())
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise ExortError(f"the session at {p} sent an unreadable reply: {data[:200]!r}") from None
    if reply.get("dropped"):
        raise ExortError(f"the session at {p} dropped the request: {reply.get('reason')}")
    return reply
