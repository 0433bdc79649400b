"""Operator keys in ``exort run``: read from a terminal (a pseudo-terminal here), queued to the supervisor."""

from __future__ import annotations

import os
import time

from safety_rig import Rig

from exort.model import RobotModel
from exort.operator_io.keyboard import KeyboardControl
from safety.state import RunState


def test_keys_pause_resume_estop_reset_on_a_terminal(robot: RobotModel) -> None:
    rig = Rig(robot)
    master, slave = os.openpty()
    with os.fdopen(slave, "r") as tty:
        keys = KeyboardControl(rig.sup, tty)
        assert keys.start()
        try:
            def press(key: bytes, expect: RunState) -> None:
                os.write(master, key)
                deadline = time.monotonic() + 2.0
                while rig.sup.state is not expect and time.monotonic() < deadline:
                    rig.step()
                    time.sleep(0.001)
                assert rig.sup.state is expect

            press(b"p", RunState.PAUSED)
            press(b"p", RunState.RUNNING)
            press(b" ", RunState.ESTOP)
            press(b"r", RunState.SAFE_OFF)
            press(b"p", RunState.RUNNING)  # resume from SAFE_OFF re-arms, then runs
            press(b"s", RunState.HOLD)
        finally:
            keys.close()
    os.close(master)
    sources = {r.source for r in rig.log.records if r.kind == "transition" and r.event in ("pause", "estop", "reset")}
    assert sources == {"keyboard"}


def test_no_terminal_no_reader(robot: RobotModel, tmp_path) -> None:  # type: ignore[no-untyped-def]
    rig = Rig(robot, arm=False)
    with open(tmp_path / "f", "w+") as f:
        assert not KeyboardControl(rig.sup, f).start()
