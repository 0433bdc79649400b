"""The command socket: owner-only permissions, no TCP, commands reach the supervisor, refusals named."""

from __future__ import annotations

import os
import socket
import stat
import threading
from pathlib import Path

import pytest
from safety_rig import Rig

from exort.model import RobotModel
from exort.operator_io.control_client import send_command
from exort.operator_io.control_socket import ControlServer
from hal.errors import HalError
from safety.state import RunState


@pytest.fixture
def served(robot: RobotModel, tmp_path: Path):  # type: ignore[no-untyped-def]
    """A running rig (loop thread cycling) with its control server on a socket under tmp_path."""
    rig = Rig(robot)
    directory = tmp_path / "exort"
    server = ControlServer(rig.sup, directory / "ctl.sock", status=lambda: {"t": rig.k * 0.001})
    server.start()
    stop = threading.Event()

    def loop() -> None:
        while not stop.is_set():
            rig.step()

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    yield rig, server
    stop.set()
    thread.join()
    server.close()


def test_socket_and_directory_are_owner_only(served) -> None:  # type: ignore[no-untyped-def]
    _, server = served
    st_dir = server.path.parent.stat()
    st_sock = server.path.stat()
    assert stat.S_ISSOCK(st_sock.st_mode)
    assert stat.S_IMODE(st_dir.st_mode) == 0o700 and st_dir.st_uid == os.getuid()
    assert stat.S_IMODE(st_sock.st_mode) == 0o600 and st_sock.st_uid == os.getuid()
    assert server._sock is not None and server._sock.family is socket.AF_UNIX


def test_commands_drive_the_state_machine(served) -> None:  # type: ignore[no-untyped-def]
    rig, server = served
    assert send_command("pause", server.path)["after"] == "PAUSED"
    assert send_command("resume", server.path)["after"] == "RUNNING"
    reply = send_command("estop", server.path)
    assert reply["ok"] and reply["before"] == "RUNNING" and reply["after"] == "ESTOP"
    assert rig.sup.state is RunState.ESTOP
    refused = send_command("pause", server.path)
    assert not refused["ok"] and "not allowed in ESTOP" in refused["reason"]
    status = send_command("status", server.path)["status"]
    assert status["state"] == "ESTOP" and status["latched_causes"] == ["exort ctl"] and status["t"] > 0
    assert send_command("reset", server.path)["after"] == "SAFE_OFF"
    assert any(r.source == "ctl" and r.cause == "estop" for r in rig.log.records if r.kind == "fault")


def test_reset_refusal_names_the_cause(served) -> None:  # type: ignore[no-untyped-def]
    rig, server = served
    rig.sup.set_estop_input(True)
    reply = send_command("reset", server.path)
    assert not reply["ok"] and "e-stop input is still pressed" in reply["reason"]
    rig.sup.set_estop_input(False)
    assert send_command("reset", server.path)["ok"]


def test_unknown_command_and_second_server_are_refused(served) -> None:  # type: ignore[no-untyped-def]
    rig, server = served
    assert "unknown command" in send_command("launch", server.path)["reason"]
    with pytest.raises(HalError, match="already serving"):
        ControlServer(rig.sup, server.path).start()


def test_open_directory_is_refused(robot: RobotModel, tmp_path: Path) -> None:
    rig = Rig(robot, arm=False)
    open_dir = tmp_path / "open"
    open_dir.mkdir(mode=0o755)
    open_dir.chmod(0o755)
    with pytest.raises(HalError, match="must be 0700"):
        ControlServer(rig.sup, open_dir / "ctl.sock").start()


def test_no_session_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(HalError, match="no running exort session"):
        send_command("status", tmp_path / "none.sock")


def test_exort_ctl_exit_codes(served, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    from exort.cli import main

    _, server = served
    assert main(["ctl", "estop", "--socket", str(server.path)]) == 0
    assert "RUNNING -> ESTOP" in capsys.readouterr().out
    assert main(["ctl", "resume", "--socket", str(server.path)]) == 1  # refused while latched
    assert "not allowed in ESTOP" in capsys.readouterr().out
    assert main(["ctl", "status", "--socket", str(tmp_path / "nothing.sock")]) == 2
    assert "exort ctl: error: no running exort session" in capsys.readouterr().err


def test_a_missing_parent_is_not_created_and_a_file_is_not_removed(robot: RobotModel, tmp_path: Path) -> None:
    """The server creates its own directory (0700), never the parents; an explicitly given path
    (``create_directory=False``) needs its directory; a file at the socket path is refused, not unlinked."""
    from exort.operator_io.socket_path import check_socket_path
    from hal.errors import ConfigError

    rig = Rig(robot, arm=False)
    deep = tmp_path / "missing" / "exort" / "ctl.sock"
    with pytest.raises(HalError, match=f"{deep.parent}: {deep.parent.parent} does not exist"):
        ControlServer(rig.sup, deep).start()
    given = tmp_path / "given" / "ctl.sock"
    with pytest.raises(HalError, match=f"{given.parent} does not exist"):
        ControlServer(rig.sup, given, create_directory=False).start()
    assert not (tmp_path / "missing").exists() and not given.parent.exists()
    with pytest.raises(ConfigError, match=f"^--socket {given}: folder {given.parent} does not exist"):
        check_socket_path(given, "--socket")
    own = tmp_path / "own"
    own.mkdir(mode=0o700)
    victim = own / "notes.txt"
    victim.write_text("keep me")
    with pytest.raises(HalError, match="exists and is not a socket"):
        ControlServer(rig.sup, victim).start()
    with pytest.raises(ConfigError, match=f"^--socket {victim}: exists and is not a socket"):
        check_socket_path(victim, "--socket")
    assert victim.read_text() == "keep me"
    long = own / ("x" * 120)
    with pytest.raises(ConfigError, match="longer than a Unix socket path may be"):
        check_socket_path(long, "--socket")
    check_socket_path(own / "ctl.sock", "--socket")  # a 0700 folder of ours: fine
