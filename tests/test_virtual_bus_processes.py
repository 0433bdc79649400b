"""python-can's ``virtual`` interface reaches only the buses of one process: ``exort run`` alone on it says
so and names the ways that work (``--emulate``, vcan), ``exort emulate`` on it says so at start, and
``exort run --emulate`` emulates the drives in the run's own process, never on a bus that may carry real
drives."""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path

import numpy as np
import pytest

from exort.assembly.build import plan_driver
from exort.cli import main
from exort.model import RobotModel
from exort.paths import CONFIG_DIR
from hal.factory import JointsSpec
from hal.types import JointCommand

_channels = itertools.count()


def _channel() -> str:
    return f"alone-{os.getpid()}-{next(_channels)}"


def _lonely_deploy(tmp_path: Path, boot_s: float = 0.2) -> Path:
    """The shipped virtual config on a channel no one else uses, with a boot-up timeout of ``boot_s``."""
    text = (CONFIG_DIR / "deploy" / "exo5_virtual.yaml").read_text()
    for old, new in {"channel: exort": f"channel: {_channel()}", "boot: 2.0": f"boot: {boot_s:g}"}.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "alone.yaml"
    path.write_text(text)
    return path


def test_run_alone_on_the_virtual_bus_says_why_no_drive_answers(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", "--backend", "can_motor", "--deploy", str(_lonely_deploy(tmp_path)), "--quiet", "--rerun", "off",
            "--socket", "off", "--out", str(tmp_path / "record")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "no drive answered on the virtual bus" in err and "only between buses of one process" in err
    assert "--emulate" in err and "vcan" in err
    assert len(err.strip().splitlines()) == 1  # one line, no traceback


def test_emulate_on_the_virtual_bus_says_only_this_process_reaches_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["emulate", "exo5_virtual", "--channel", _channel(), "--duration", "0"]) == 0
    err = capsys.readouterr().err
    assert "only this process can reach these drives" in err and "--emulate" in err and "vcan" in err


def test_emulate_on_vcan_says_nothing_of_processes(capsys: pytest.CaptureFixture[str],
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """Started on socketcan (no bus opened here: the emulator's start and stop are stubbed), the note of
    the virtual interface is not printed."""
    from drivers.can_motor.emulator import DriveEmulator

    monkeypatch.setattr(DriveEmulator, "start", lambda self: None)
    monkeypatch.setattr(DriveEmulator, "stop", lambda self: None)
    assert main(["emulate", "exo5_virtual", "--interface", "socketcan", "--channel", "vcan9", "--duration", "0"]) == 0
    out = capsys.readouterr()
    assert "on socketcan/vcan9" in out.out  # it started (the start line) ...
    assert "only this process" not in out.err  # ... and said nothing of processes


@pytest.mark.parametrize(("args", "message"), [
    (["--backend", "sim"], "--emulate emulates CAN drives: it needs --backend can_motor, not sim"),
    (["--backend", "can_motor", "--deploy", "exo5_can0_full_400hz"],
     "bus: --emulate: bus socketcan/can0 may carry real drives"),
])
def test_run_emulate_refuses_what_it_cannot_emulate(args: list[str], message: str, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", *args, "--emulate", "--quiet", "--rerun", "off", "--socket", "off",
                 "--out", str(tmp_path / "record")]) == 2
    assert message in capsys.readouterr().err


def test_emulate_brings_up_drives_emulated_in_this_process(robot: RobotModel, tmp_path: Path) -> None:
    """``--emulate``'s driver: the drives answer inside the master's sends, so bring-up and a cycle need no
    second process and no thread of the emulator's; shutdown stops the emulated drives."""
    setup = plan_driver("can_motor", str(_lonely_deploy(tmp_path, boot_s=2.0)), robot, emulate=True)
    q0 = np.array([0.2, 0.2, 0.0, 0.5, 0.0])
    joints = setup.plan.build(JointsSpec(tuple(robot.joint_names), 1.0 / setup.plan.rate_hz, "wall", q0))
    with joints:
        joints.configure()
        joints.activate()
        joints.write(JointCommand(robot.gravity(q0)))
        state = joints.read()
        assert set(joints.drive_states().values()) == {"OPERATION ENABLED"}  # type: ignore[attr-defined]
        assert np.allclose(state.q, q0, atol=1e-2)  # the emulated arm starts at the loop's initial pose
    assert joints.emulator.bus is None  # type: ignore[attr-defined]  # stopped with the master


def test_a_record_of_emulated_drives_says_so(tmp_path: Path) -> None:
    """A session on ``--emulate`` must never pass for a patient's session on real drives: its record says
    the drives were emulated (whatever the session's outcome on this machine)."""
    from test_cli_validation import SHORT_SESSION

    session, out = tmp_path / "short.yaml", tmp_path / "record"
    session.write_text(SHORT_SESSION)
    main(["run", "--backend", "can_motor", "--emulate", "--session", str(session), "--quiet", "--rerun", "off",
          "--socket", "off", "--out", str(out)])
    meta = json.loads((out / "meta.json").read_text())
    assert meta["backend"] == "can_motor" and meta["emulated"] is True
