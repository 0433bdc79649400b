"""The interaction monitors in the supervisor (lockstep rig): a torque above the patient's bound for the
monitor's window trips in the cycle the window fills, and its reaction (yield: PAUSED; stop2: FAULT)
starts in that same cycle; a spasticity catch (a sudden torque opposing the motion) pauses and the
event log names it; nothing is checked while the run is not RUNNING."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from safety_rig import PERIOD, Rig, edit_from

from exort.assembly.safety_config import load_safety
from exort.model import RobotModel
from hal.errors import ConfigError
from hal.types import JointState
from safety.interaction import InteractionSettings
from safety.reactions import Cause, Reaction
from safety.state import Event, RunState

LIMIT = np.array([10.0, 10.0, 6.0, 6.0, 3.0])
K = 50


def _rig(robot: RobotModel, **kw: object) -> Rig:
    rig = Rig(robot, interaction_limit=LIMIT, **kw)  # type: ignore[arg-type]
    assert rig.sup.state is RunState.RUNNING
    return rig


def _push(rig: Rig, joint: int, value: float, cycles: int) -> int:
    """From ``K`` cycles after the start, ``value`` N·m on ``joint`` for ``cycles`` cycles, else 0; returns
    the first pushed cycle."""
    start = rig.k + K

    def edit(s: JointState) -> None:
        tau = np.zeros(5)
        if start <= rig.k < start + cycles:
            tau[joint] = value
        s.tau_interaction = tau

    edit_from(rig, 0, edit)
    return start


@pytest.mark.parametrize(("reaction", "after"), [(Reaction.YIELD, RunState.PAUSED), (Reaction.STOP2, RunState.FAULT)])
def test_a_torque_over_the_bound_trips_when_the_window_fills_and_reacts_in_that_cycle(
        robot: RobotModel, reaction: Reaction, after: RunState) -> None:
    rig = _rig(robot, reactions={Cause.INTERACTION_TORQUE: reaction})
    window = math.ceil(InteractionSettings().window / PERIOD - 1e-9)
    start = _push(rig, 3, -6.5, 10 * window)
    rig.run(K + 2 * window)
    states = {c.cycle: c.state for c in rig.history}
    trip = start + window - 1  # the window's last cycle
    assert states[trip - 1] is RunState.RUNNING
    assert states[trip] is after
    rec = [r for r in rig.log.records if r.cause == "interaction_torque" and r.kind in ("warning", "fault")]
    assert len(rec) == 1 and rec[0].cycle == trip and rec[0].joint == 3
    assert "elbow_flexion" in rec[0].message(robot.joint_names)


def test_a_push_shorter_than_the_window_does_not_trip(robot: RobotModel) -> None:
    rig = _rig(robot)
    window = math.ceil(InteractionSettings().window / PERIOD - 1e-9)
    _push(rig, 0, 12.0, window - 1)
    rig.run(K + 3 * window)
    assert rig.sup.state is RunState.RUNNING
    assert not [r for r in rig.log.records if r.cause == "interaction_torque"]


def test_a_spasticity_catch_pauses_and_the_event_log_names_it(robot: RobotModel) -> None:
    rig = _rig(robot)
    s = InteractionSettings()
    start = rig.k + K
    rate = 2.0 * s.catch_rate  # N·m/s, opposing a joint moving at 1 rad/s

    def edit(st: JointState) -> None:
        st.dq = st.dq.copy()
        st.dq[3] = 1.0
        tau = np.zeros(5)
        tau[3] = -max(rig.k - start, 0) * rate * PERIOD
        st.tau_interaction = tau

    edit_from(rig, 0, edit)
    rig.run(K + 100)
    # the first cycle whose opposing torque reaches catch_torque
    trip = start + math.ceil(s.catch_torque / (rate * PERIOD) - 1e-9)
    states = {c.cycle: c.state for c in rig.history}
    assert states[trip - 1] is RunState.RUNNING and states[trip] is RunState.PAUSED
    rec = [r for r in rig.log.records if r.cause == "spasticity_catch" and r.kind == "warning"]
    assert len(rec) == 1 and rec[0].cycle == trip
    assert "spasticity catch" in rec[0].message(robot.joint_names)


def test_a_torque_along_the_motion_is_no_catch(robot: RobotModel) -> None:
    rig = _rig(robot)
    start = rig.k + K

    def edit(st: JointState) -> None:
        st.dq = st.dq.copy()
        st.dq[3] = 1.0
        tau = np.zeros(5)
        tau[3] = min(max(rig.k - start, 0) * 0.2, 5.0)  # pushes along the motion, under the bound
        st.tau_interaction = tau

    edit_from(rig, 0, edit)
    rig.run(K + 100)
    assert rig.sup.state is RunState.RUNNING


def test_the_monitors_rest_while_the_run_is_held(robot: RobotModel) -> None:
    rig = _rig(robot)
    rig.sup.fire(Event.PAUSE, "test")
    _push(rig, 0, 50.0, 1000)
    rig.run(K + 200)
    assert not [r for r in rig.log.records if r.cause == "interaction_torque"]


@pytest.mark.parametrize(("text", "key", "message"), [
    ("interaction: {window: 5}\n", "interaction.window", "value 5.0 is outside [0.001, 1.0]"),
    ("reactions: {position_rom: yield}\n", "reactions", "reaction 'yield' is not allowed for position_rom"),
    ("reactions: {spasticity_catch: warn}\n", "reactions", "reaction 'warn' is not allowed for spasticity_catch"),
])
def test_a_bad_interaction_setting_is_refused_naming_file_and_key(tmp_path: Path, text: str, key: str,
                                                                   message: str) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_safety(path)
    assert str(err.value).startswith(f"{path}: {key}: ") and message in str(err.value)
    assert "\n" not in str(err.value)
