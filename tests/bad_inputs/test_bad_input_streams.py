"""Bad inputs that a strategy finds better than a list: mutated configs, control-socket lines, CAN frames.

- Configs: a shipped session, patient, safety, scenario, controller or deploy file with one key (any leaf of
  the file) set to a generated value, read by its loader: loaded, or one ``ConfigError`` line that starts
  with the file's path; never another exception.
- Control socket: lines of arbitrary bytes to a ``ControlServer``: each gets one JSON reply line (or the
  connection is closed), and the server still answers ``status`` afterwards.
- CAN frames: arbitrary COB-IDs, DLCs and payloads (malformed SDOs, unknown COB-IDs) sent on python-can's
  ``virtual`` bus into running emulated drives and their master: the emulator's thread never fails, and
  the master's next cycles either read or raise a ``HalError`` (a clean fault), nothing else.
Waits are bounded by ``HANG`` only to catch a hang; no duration is asserted.
"""

from __future__ import annotations

import itertools
import json
import socket
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can
import pytest
import yaml
from bad_input_cases import set_key
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exort.model import RobotModel, load_robot
from exort.paths import CONFIG_DIR
from hal.errors import ConfigError, HalError

HANG = 30.0
ROBOT = load_robot()
_names = itertools.count()


def _leaves(data: Any, prefix: str = "") -> list[str]:
    """Every leaf key path of ``data`` (``a.b[0].c``)."""
    if isinstance(data, dict):
        return [p for k, v in data.items() for p in _leaves(v, f"{prefix}.{k}" if prefix else str(k))]
    if isinstance(data, list) and data and isinstance(data[0], (dict, list)):
        return [p for i, v in enumerate(data) for p in _leaves(v, f"{prefix}[{i}]")]
    return [prefix]


def _loaders() -> dict[str, tuple[Path, Callable[[Path], object]]]:
    from exort.assembly.deploy_config import load_deploy
    from exort.assembly.safety_config import load_safety
    from exort.controllers import make_controller
    from exort.research.scenario import load_scenario
    from exort.trajectory.patient import load_patient
    from exort.trajectory.session import load_session

    patient = load_patient("default", ROBOT)
    return {
        "session": (CONFIG_DIR / "sessions" / "elbow_forearm.yaml", lambda p: load_session(p, patient)),
        "patient": (CONFIG_DIR / "patients" / "default.yaml", lambda p: load_patient(p, ROBOT)),
        "safety": (CONFIG_DIR / "safety" / "default.yaml", load_safety),
        "scenario": (CONFIG_DIR / "scenarios" / "paper_s2.yaml", load_scenario),
        "controller": (CONFIG_DIR / "controllers" / "adtsmc_exp.yaml", lambda p: make_controller(p, ROBOT)),
        "deploy": (CONFIG_DIR / "deploy" / "exo5_vcan_500hz.yaml",
                   lambda p: load_deploy(p, robot=ROBOT, enforce_bus_load=False)),
    }


LOADERS = _loaders()
VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-10**12, max_value=10**12), st.floats(),
    st.text(max_size=20), st.lists(st.floats(allow_nan=False, width=32), max_size=6),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)


@pytest.mark.parametrize("kind", sorted(LOADERS))
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_a_mutated_config_is_loaded_or_refused_in_one_line(kind: str, data: st.DataObject, tmp_path: Path) -> None:
    shipped, load = LOADERS[kind]
    base = yaml.safe_load(shipped.read_text())
    key = data.draw(st.sampled_from(_leaves(base)), label="key")
    value = data.draw(VALUES, label="value")
    path = tmp_path / f"{kind}-{next(_names)}.yaml"
    path.write_text(yaml.safe_dump(set_key(base, key, value), sort_keys=False, allow_unicode=True))
    try:
        load(path)
    except ConfigError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(str(path)), str(exc)


# ---- the control socket ------------------------------------------------------------------------------
def _ask(path: Path, line: bytes) -> dict[str, Any] | None:
    """Send one line; its JSON reply, or None when the server closed the connection instead."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        sock.settimeout(HANG)
        sock.connect(str(path))
        sock.sendall(line + b"\n")
        data = b""
        try:
            while not data.endswith(b"\n"):
                chunk = sock.recv(65536)
                if not chunk:
                    break
                data += chunk
        except ConnectionResetError:
            return None
    if not data:
        return None
    assert data.count(b"\n") == 1, data
    reply: dict[str, Any] = json.loads(data)
    return reply


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(lines=st.lists(st.binary(max_size=200).filter(lambda b: b"\n" not in b), min_size=1, max_size=8))
def test_control_socket_lines_get_one_reply_and_the_server_stays_up(lines: list[bytes], robot: RobotModel,
                                                                   tmp_path: Path) -> None:
    from safety_rig import Rig

    from exort.operator_io.control_socket import ControlServer

    folder = tmp_path / f"s{next(_names)}"
    with ControlServer(Rig(robot).sup, folder / "ctl.sock") as server:
        for line in lines:
            reply = _ask(server.path, line)
            assert reply is None or isinstance(reply.get("ok"), bool), reply
        status = _ask(server.path, b"status")
        assert status is not None and status["ok"], status


# ---- CAN frames into the emulated drives and their master -----------------------------------------------
FRAMES = st.lists(st.tuples(st.integers(min_value=0, max_value=0x7FF), st.binary(max_size=8)), min_size=1,
                  max_size=12)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frames=FRAMES)
def test_arbitrary_can_frames_never_break_the_emulator_or_the_master(frames: list[tuple[int, bytes]],
                                                                    robot: RobotModel) -> None:
    from can_rig import rig

    with rig(robot) as r:
        injector = can.Bus(interface="virtual", channel=r.cfg.bus.channel)
        try:
            for cob_id, payload in frames:
                injector.send(can.Message(arbitration_id=cob_id, data=payload, is_extended_id=False))
            r.emu.pump()
            try:
                r.run(5)
            except HalError as exc:  # a clean fault: one line
                assert "\n" not in str(exc), str(exc)
        finally:
            injector.shutdown()
        assert r.emu.error is None, repr(r.emu.error)
