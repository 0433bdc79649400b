"""``exort ctl`` when it cannot reach a session: one line saying why, exit status 2, never a traceback."""

from __future__ import annotations

import socket
import threading
from pathlib import Path

import pytest

from exort.cli import main
from exort.operator_io.control_client import connect_error


def ctl(path: Path, capsys: pytest.CaptureFixture[str], timeout: float | None = None) -> tuple[int, str]:
    argv = ["ctl", "estop", "--socket", str(path)] + ([] if timeout is None else ["--timeout", str(timeout)])
    code = main(argv)
    captured = capsys.readouterr()
    assert captured.out == ""
    return code, captured.err


def listening(path: Path, backlog: int) -> socket.socket:
    """A socket at ``path`` that never accepts: connections wait in its queue of ``backlog``."""
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.bind(str(path))
    sock.listen(backlog)
    return sock


def test_no_socket_file_says_no_session_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err = ctl(tmp_path / "none.sock", capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert "no running exort session" in err and "no socket" in err and "--socket" in err


def test_a_stale_socket_is_connection_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stale.bind(str(tmp_path / "stale.sock"))  # bound, never listening: what a killed session leaves
    try:
        code, err = ctl(tmp_path / "stale.sock", capsys)
    finally:
        stale.close()
    assert code == 2 and err.count("\n") == 1 and "connection refused" in err, err


def test_a_full_backlog_is_server_full_not_a_traceback(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "full.sock"
    listener = listening(path, 0)  # the queue fills at once
    waiting: list[socket.socket] = []
    try:
        while True:
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.setblocking(False)
            waiting.append(s)
            try:
                s.connect(str(path))
            except BlockingIOError:
                break
        code, err = ctl(path, capsys, timeout=0.2)
    finally:
        for s in waiting:
            s.close()
        listener.close()
    assert code == 2 and err.count("\n") == 1 and "server full" in err, err


def test_a_session_that_never_answers_is_timed_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "mute.sock"
    listener = listening(path, 8)  # the connection is queued, never answered
    try:
        code, err = ctl(path, capsys, timeout=0.2)
    finally:
        listener.close()
    assert code == 2 and err.count("\n") == 1 and "did not answer" in err, err


def test_permission_denied_is_named() -> None:
    """Root passes every permission check, so the message is checked on the error itself."""
    message = connect_error(Path("/run/x/ctl.sock"), PermissionError(13, "Permission denied"), 3.0)
    assert message.startswith("cannot connect to /run/x/ctl.sock: permission denied") and "\n" not in message


def answer_once(path: Path, reply: bytes) -> threading.Thread:
    """A stand-in session on ``path`` that answers one connection with ``reply`` (nothing: it just closes)."""
    listener = listening(path, 1)

    def serve() -> None:
        with listener:
            conn, _ = listener.accept()
            with conn:
                conn.recv(256)
                conn.sendall(reply)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    return thread


@pytest.mark.parametrize(("reply", "message"), [
    (b'{"ok": false, "dropped": true, "reason": "server full: too many clients connected"}\n',
     "dropped the request: server full: too many clients connected"),
    (b"", "closed the connection without an answer"),
    (b"\xff\xfe garbage\n", "sent an unreadable reply"),
])
def test_a_dropped_or_missing_reply_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], reply: bytes, message: str
) -> None:
    thread = answer_once(tmp_path / "s.sock", reply)
    code, err = ctl(tmp_path / "s.sock", capsys, timeout=30.0)
    thread.join(30.0)
    assert code == 2 and err.count("\n") == 1 and message in err, err
