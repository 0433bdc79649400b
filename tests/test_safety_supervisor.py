"""The supervisor as a whole: operator requests, e-stop in every moving state, reset refusal, the event
log file, and the property that nothing beyond the torque or torque-rate limits is ever written."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from safety_rig import PERIOD, Q0, Rig

from exort.model import RobotModel
from hal.types import JointState
from safety.monitors import MonitorSettings
from safety.reactions import Cause, Reaction
from safety.state import Event, RunState
from safety.verdict import Action


def test_pause_resume_stop_flow(robot: RobotModel) -> None:
    rig = Rig(robot)
    rig.run(20)
    assert rig.sup.request("pause", "test").wait(0) is None  # applied by the next check, not before
    rig.step()
    assert rig.sup.state is RunState.PAUSED and rig.history[-1].action is Action.STOP
    rig.run(400)
    rig.sup.request("resume", "test")
    rig.step()
    assert rig.sup.state is RunState.RUNNING and rig.sup.verdict.entered
    req = rig.sup.request("stop", "test")
    rig.run(400)
    assert req.result is not None and req.result.after is RunState.STOPPING
    assert rig.sup.state is RunState.HOLD  # category 2 (default): at rest, then held
    assert [r.event for r in rig.log.records if r.kind == "transition"][-4:] == ["pause", "resume", "stop", "stopped"]


def test_category1_operator_stop_ends_in_safe_off(robot: RobotModel) -> None:
    rig = Rig(robot, reactions={Cause.STOP: Reaction.STOP1})
    rig.sup.request("stop", "test")
    rig.run(400)
    assert rig.sup.state is RunState.SAFE_OFF and rig.history[-1].brake


@pytest.mark.parametrize("during", [RunState.RUNNING, RunState.PAUSED, RunState.STOPPING])
def test_estop_during_each_moving_state(robot: RobotModel, during: RunState) -> None:
    rig = Rig(robot)
    # a movement, so PAUSED and STOPPING are caught while decelerating
    begun = rig.k

    def move(t: float, s: JointState) -> np.ndarray:
        target = Q0.copy()
        target[3] += 0.5 * (rig.k - begun) * PERIOD
        return rig.pd_gravity(target)(t, s)

    rig.run(100, move)
    if during is RunState.PAUSED:
        rig.sup.request("pause", "test")
    elif during is RunState.STOPPING:
        rig.sup.request("stop", "test")
    rig.step(move)
    rig.run(5, move)
    assert rig.sup.state is during
    at = rig.k
    rig.sup.request("estop", "ctl")
    rig.run(50, move)
    c = rig.history[at]
    assert c.state is RunState.ESTOP and c.brake and (c.command == 0).all()
    assert all(h.brake for h in rig.history[at:])
    rec = rig.first_fault(Cause.ESTOP)
    assert rec.cycle == at and rec.before == during and rec.after == "ESTOP" and rec.source == "ctl"
    # latched: pause / resume / stop are refused; reset leads to SAFE_OFF (brakes), arming needs ARM
    for e in ("resume", "stop", "pause"):
        assert not rig.sup.fire(Event(e), "test").accepted
    assert rig.sup.fire(Event.RESET, "test").accepted and rig.sup.state is RunState.SAFE_OFF


def test_reset_refused_while_estop_input_pressed_then_accepted(robot: RobotModel) -> None:
    rig = Rig(robot)
    rig.sup.set_estop_input(True)
    rig.run(5)
    assert rig.sup.state is RunState.ESTOP
    refused = rig.sup.fire(Event.RESET, "test")
    assert not refused.accepted and "e-stop input is still pressed" in refused.reason
    assert rig.log.records[-1].kind == "refused" and "still pressed" in rig.log.records[-1].message(robot.joint_names)
    rig.sup.set_estop_input(False)
    assert rig.sup.fire(Event.RESET, "test").accepted
    # from SAFE_OFF, resume re-arms and then runs again
    rig.sup.request("resume", "test")
    rig.run(200)
    assert rig.sup.state is RunState.RUNNING and rig.history[-1].action is Action.CONTROL


def test_reset_refused_while_the_stop_decelerates(robot: RobotModel) -> None:
    rig = Rig(robot)
    rig.plant.dq[3] = 2.0  # moving fast
    q_ref = Q0.copy()
    q_ref[0] += 0.5
    rig.step(None, q_ref)  # a tracking-error trip: category 2, decelerating from 2 rad/s
    assert rig.sup.state is RunState.FAULT and rig.sup.category == 2
    rig.step()
    refused = rig.sup.fire(Event.RESET, "test")
    assert not refused.accepted and "decelerating" in refused.reason
    rig.run(400)
    assert rig.sup.fire(Event.RESET, "test").accepted


def test_event_log_file_is_json_lines_and_fsynced_on_faults(robot: RobotModel, tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    synced: list[int] = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real_fsync(fd))[1])
    path = tmp_path / "events.jsonl"
    rig = Rig(robot, arm=False)
    rig.log.path = path
    rig.log.start()
    rig.sup.fire(Event.ARM, "test")
    rig.run(100)
    assert not synced  # transitions are flushed lazily, not fsynced
    rig.sup.request("estop", "test")
    rig.step()
    deadline = time.monotonic() + 2.0
    while not synced and time.monotonic() < deadline:
        time.sleep(0.01)
    assert synced, "a fault was not fsynced"
    lines = [json.loads(x) for x in path.read_text().splitlines()]  # on disk before close
    fault = next(x for x in lines if x["kind"] == "fault")
    assert fault["cause"] == "estop" and fault["before"] == "HOLD" and fault["after"] == "ESTOP"
    assert fault["cycle"] == rig.k - 1 and len(fault["q"]) == 5 and fault["t_wall"] > 1e9 and fault["t_mono"] > 0
    rig.log.close()
    assert len(path.read_text().splitlines()) == len(rig.log.records)


# ---- the property: nothing beyond limits is ever written ---------------------------------------------

segment = st.tuples(
    st.sampled_from(["normal", "nan", "huge", "step", "inf", "noise"]),
    st.integers(1, 300),  # cycles
    st.integers(0, 4),  # joint
    st.floats(-1e6, 1e6),  # amplitude
)
operator = st.tuples(st.integers(0, 3000), st.sampled_from(["pause", "resume", "stop", "estop", "reset", "arm"]))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(segments=st.lists(segment, min_size=1, max_size=20), ops=st.lists(operator, max_size=15),
       seed=st.integers(0, 2**16))
def test_random_controller_outputs_never_exceed_torque_or_rate_limits(
    robot: RobotModel, segments: list[tuple[str, int, int, float]], ops: list[tuple[int, str]], seed: int
) -> None:
    rig = Rig(robot)
    hold = rig.pd_gravity(Q0)
    rng = np.random.default_rng(seed)
    plan: list[tuple[str, int, float]] = [(k, j, a) for k, n, j, a in segments for _ in range(n)]
    requests = dict(ops)

    def controller(t: float, s: JointState) -> np.ndarray:
        kind, j, a = plan[min(rig.k - start, len(plan) - 1)]
        tau = hold(t, s)
        if kind == "nan":
            tau[j] = np.nan
        elif kind == "inf":
            tau[j] = np.inf * np.sign(a or 1.0)
        elif kind == "huge":
            tau[j] = a * 1e3
        elif kind == "step":
            tau[j] += a
        elif kind == "noise":
            tau += rng.normal(0.0, abs(a) ** 0.5, 5)
        return tau

    start = rig.k
    for i in range(max(len(plan), 2000)):
        if i in requests:
            rig.sup.request(requests[i], "test")
        if i % 500 == 499 and rig.sup.state in (RunState.FAULT, RunState.ESTOP):
            rig.sup.request("reset", "test")
            rig.sup.request("resume", "test")
        rig.step(controller)
    peak = robot.torque_peak
    step = robot.torque_rate_limit * PERIOD
    last = np.zeros(5)
    for c in rig.history:
        if c.brake:
            assert (c.command == 0).all()
            last = np.zeros(5)
            continue
        assert np.isfinite(c.command).all()
        assert (np.abs(c.command) <= peak).all()
        assert (np.abs(c.command - last) <= step * (1 + 1e-9)).all(), (c.cycle, c.command, last)
        last = c.command


def test_estop_configured_as_category1_decelerates_then_brakes(robot: RobotModel) -> None:
    rig = Rig(robot, reactions={Cause.ESTOP: Reaction.STOP1})
    rig.plant.dq[3] = 1.5  # the elbow moving
    rig.step()
    at = rig.k
    rig.sup.request("estop", "test")
    rig.run(400)
    assert rig.history[at].action is Action.STOP and not rig.history[at].brake  # decelerating first
    k_brake = next(c.cycle for c in rig.history if c.brake and c.cycle >= at)
    assert (k_brake - at) * PERIOD <= 0.3
    assert abs(rig.history[k_brake - 1].dq[3]) < 0.02  # at rest when the brakes engage
    assert all(c.brake and (c.command == 0).all() for c in rig.history[k_brake:])
    assert rig.sup.state is RunState.ESTOP


def test_a_single_late_cycle_or_repeated_sample_does_not_refuse_a_reset(robot: RobotModel) -> None:
    """overrun_streak and stale_state are streaks: one late cycle, or one repeated sample, is not their
    condition, so it does not refuse a reset in the cycle it happens (a refusal naming a cause that never
    tripped); a streak as long as its limit does, while it lasts."""
    rig = Rig(robot)
    rig.run(20)
    rig.sup.fire(Event.ESTOP, "test")
    rig.run(20)
    assert rig.sup.state is RunState.ESTOP
    late = rig.k
    rig.overrun = lambda k: k == late
    rig.step()
    assert rig.sup.monitors.overrun_count == 1
    assert rig.sup.persisting() == [], rig.sup.persisting()
    rig.overrun = lambda k: k >= late  # now a streak
    rig.run(MonitorSettings().overrun_streak + 1)
    assert any(c.startswith("overrun_streak") for c in rig.sup.persisting())
    rig.overrun = lambda k: False
    rig.step()
    last: list[JointState] = []
    repeat = rig.k + 1

    def repeated(s: JointState) -> JointState:  # one sample repeated whole (the same stamp)
        if rig.k == repeat and last:
            return last[0]
        last[:] = [s.copy()]
        return s

    rig.read_hook = repeated
    rig.run(2)
    assert rig.sup.monitors.stale_count == 1
    assert rig.sup.persisting() == [], rig.sup.persisting()
    assert rig.sup.fire(Event.RESET, "test").accepted
