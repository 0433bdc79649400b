"""The control socket under load: an e-stop is never delayed by another client.

The loop here is the test thread (``Rig.step``, lockstep): no cycle runs while the test waits, so "the
e-stop is queued before the next cycle runs" is checked by waiting on the supervisor's request queue (a
spy on ``request``), then stepping one cycle. Waits are bounded by generous timeouts that only catch a
hang; no duration is asserted.
"""

from __future__ import annotations

import json
import socket
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from safety_rig import Rig

from exort.model import RobotModel
from exort.operator_io.control_socket import ARRIVED, CAUSE, ControlServer
from safety.state import Event, RunState

HANG = 30.0  # s: bounds a wait that would otherwise hang; never a latency assertion


class Spy:
    """Wraps ``supervisor.request``: records each queued event and wakes a waiter."""

    def __init__(self, rig: Rig) -> None:
        self.events: list[Event] = []
        self._changed = threading.Condition()
        original = rig.sup.request

        def request(event: Event | str, source: str = "operator", cause: str = "") -> Any:
            req = original(event, source, cause)
            with self._changed:
                self.events.append(Event(event))
                self._changed.notify_all()
            return req

        rig.sup.request = request  # type: ignore[method-assign]

    def wait_for(self, predicate: Callable[[list[Event]], bool]) -> list[Event]:
        with self._changed:
            assert self._changed.wait_for(lambda: predicate(self.events), HANG), self.events
            return list(self.events)


def connect(path: Path, send: bytes = b"") -> socket.socket:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(HANG)
    sock.connect(str(path))
    if send:
        sock.sendall(send)
    return sock


def reply_of(sock: socket.socket) -> dict[str, Any]:
    data = b""
    while not data.endswith(b"\n"):
        chunk = sock.recv(65536)
        if not chunk:
            break
        data += chunk
    result: dict[str, Any] = json.loads(data)
    return result


def closed(sock: socket.socket) -> bool:
    """The server closed ``sock`` (a reset when it left bytes unread)."""
    try:
        return sock.recv(1) == b""
    except ConnectionResetError:
        return True


@pytest.fixture
def rig(robot: RobotModel) -> Rig:
    return Rig(robot)


@pytest.fixture
def crowd() -> Iterator[list[socket.socket]]:
    clients: list[socket.socket] = []
    yield clients
    for c in clients:
        c.close()


def test_estop_is_applied_at_the_next_cycle_with_100_clients_connected(
    rig: Rig, tmp_path: Path, crowd: list[socket.socket]
) -> None:
    """50 idle clients (connected, silent) and 50 slow-loris clients (a partial line, never finished)."""
    spy = Spy(rig)
    with ControlServer(rig.sup, tmp_path / "exort" / "ctl.sock") as server:
        crowd += [connect(server.path) for _ in range(50)]
        crowd += [connect(server.path, b"est") for _ in range(50)]
        estop = connect(server.path, b"estop\n")
        assert spy.wait_for(lambda events: Event.ESTOP in events) == [Event.ESTOP]  # queued, no cycle run
        cycle = rig.k
        rig.step()
        assert rig.sup.state is RunState.ESTOP and rig.k == cycle + 1  # applied by the next cycle
        reply = reply_of(estop)
        assert reply["ok"] and reply["before"] == "RUNNING" and reply["after"] == "ESTOP", reply
        estop.close()


def test_estop_and_stop_are_queued_before_the_other_commands_of_one_wake_up(
    rig: Rig, tmp_path: Path, crowd: list[socket.socket]
) -> None:
    """The server driven by hand (no thread): five lines arrive together and are read in one wake-up."""
    spy = Spy(rig)
    server = ControlServer(rig.sup, tmp_path / "exort" / "ctl.sock")
    server.start(thread=False)
    try:
        crowd += [connect(server.path, line) for line in (b"pause\n", b"resume\n", b"estop\n", b"stop\n")]
        server.serve_once(HANG)
        assert spy.events == [Event.ESTOP, Event.STOP, Event.PAUSE, Event.RESUME]
        rig.step()
        assert rig.sup.state is RunState.ESTOP
        while server.busy:
            server.serve_once(HANG)
        pause, resume, estop, stop = (reply_of(c) for c in crowd)
    finally:
        server.close()
    assert estop["ok"] and estop["after"] == "ESTOP"
    for refused in (pause, resume, stop):
        assert not refused["ok"] and "not allowed in ESTOP" in refused["reason"], refused


def test_garbage_and_overlong_lines_drop_that_client_only(
    rig: Rig, tmp_path: Path, crowd: list[socket.socket]
) -> None:
    spy = Spy(rig)
    with ControlServer(rig.sup, tmp_path / "exort" / "ctl.sock") as server:
        crowd.append(connect(server.path, b"sto"))  # a slow-loris beside them, untouched
        garbage = connect(server.path, b"\xff\xfe\x00es\x07top\n")
        overlong = connect(server.path, b"x" * 10_000)
        for sock, reason in ((garbage, "not a command"), (overlong, "longer than")):
            reply = reply_of(sock)
            assert reply["ok"] is False and reply["dropped"] is True and reason in reply["reason"], reply
            assert closed(sock)
        stop = connect(server.path, b"stop\n")
        spy.wait_for(lambda events: Event.STOP in events)
        rig.step()
        assert reply_of(stop)["after"] == "STOPPING"
        assert spy.events == [Event.STOP]  # the garbage never became a request


def test_an_idle_client_is_closed_after_the_timeout_and_others_are_served(
    rig: Rig, tmp_path: Path, crowd: list[socket.socket]
) -> None:
    spy = Spy(rig)
    with ControlServer(rig.sup, tmp_path / "exort" / "ctl.sock", idle_timeout_s=0.2) as server:
        loris = connect(server.path, b"esto")
        reply = reply_of(loris)
        assert reply["dropped"] is True and "timed out" in reply["reason"], reply
        estop = connect(server.path, b"estop\n")
        spy.wait_for(lambda events: Event.ESTOP in events)
        rig.step()
        assert reply_of(estop)["after"] == "ESTOP"
        estop.close()
        loris.close()


def test_a_full_server_drops_its_oldest_incomplete_client_for_a_new_one(
    rig: Rig, tmp_path: Path, crowd: list[socket.socket]
) -> None:
    spy = Spy(rig)
    with ControlServer(rig.sup, tmp_path / "exort" / "ctl.sock", max_clients=4) as server:
        crowd += [connect(server.path, b"e") for _ in range(4)]
        estop = connect(server.path, b"estop\n")
        oldest = reply_of(crowd[0])  # the fifth connection needs room: the first one to connect goes
        assert oldest["dropped"] is True and "too many clients" in oldest["reason"], oldest
        spy.wait_for(lambda events: Event.ESTOP in events)
        rig.step()
        assert reply_of(estop)["after"] == "ESTOP"
        estop.close()


def test_status_and_reset_do_not_hold_up_an_estop(rig: Rig, tmp_path: Path) -> None:
    """A reset that blocks its caller (as the CAN drives' fault reset does) runs off the socket's thread."""
    spy = Spy(rig)
    release = threading.Event()
    entered = threading.Event()
    queue = rig.sup.request

    def slow_reset(event: Event | str, source: str = "operator", cause: str = "") -> Any:
        if Event(event) is Event.RESET:
            entered.set()
            assert release.wait(HANG)
        return queue(event, source, cause)

    rig.sup.request = slow_reset  # type: ignore[method-assign]
    with ControlServer(rig.sup, tmp_path / "exort" / "ctl.sock") as server:
        reset = connect(server.path, b"reset\n")
        assert entered.wait(HANG)
        estop = connect(server.path, b"estop\n")
        spy.wait_for(lambda events: Event.ESTOP in events)
        rig.step()
        assert reply_of(estop)["after"] == "ESTOP"
        release.set()
        spy.wait_for(lambda events: Event.RESET in events)
        rig.step()
        assert reply_of(reset)["after"] == "SAFE_OFF"
        reset.close()
        estop.close()


def test_estop_cause_names_its_arrival_cycle_and_the_log_its_applied_cycle(
    rig: Rig, tmp_path: Path, crowd: list[socket.socket]
) -> None:
    """The loop's cycle when the line is read is in the cause; the applied cycle is the record's own."""
    spy = Spy(rig)
    for _ in range(7):
        rig.step()
    with ControlServer(rig.sup, tmp_path / "exort" / "ctl.sock", cycle=lambda: rig.k) as server:
        crowd.append(connect(server.path, b"estop\n"))
        spy.wait_for(lambda events: Event.ESTOP in events)
        arrival = rig.k  # no cycle runs while the test waits: the line was read in this one
        rig.step()
        assert reply_of(crowd[0])["after"] == "ESTOP"
    cause = ARRIVED.format(cause=CAUSE, cycle=arrival)
    assert cause != CAUSE and str(arrival) in cause
    transition = [r for r in rig.log.records if r.kind == "transition" and r.event == "estop"]
    assert [(r.cause, r.cycle) for r in transition] == [(cause, arrival)]  # applied at the next check
    assert [r.detail for r in rig.faults() if r.source == "ctl"] == [cause]
