"""The run state machine: every row of the transition table, every refused pair, latching and reset."""

from __future__ import annotations

import itertools

import pytest

from safety.state import LATCHED, TRANSITIONS, Event, RunState, RunStateMachine

ALL_PAIRS = list(itertools.product(RunState, Event))
REFUSED = [p for p in ALL_PAIRS if p not in TRANSITIONS]


@pytest.mark.parametrize(("state", "event"), list(TRANSITIONS), ids=lambda x: str(x))
def test_every_row_of_the_table_is_accepted(state: RunState, event: Event) -> None:
    m = RunStateMachine(state)
    tr = m.fire(event, cause="test")
    assert tr.accepted, tr.reason
    assert (tr.before, tr.after) == (state, TRANSITIONS[(state, event)])
    assert m.state is TRANSITIONS[(state, event)]


@pytest.mark.parametrize(("state", "event"), REFUSED, ids=lambda x: str(x))
def test_every_other_pair_is_refused(state: RunState, event: Event) -> None:
    m = RunStateMachine(state)
    tr = m.fire(event)
    assert not tr.accepted
    assert m.state is state and tr.after is state
    assert event.value in tr.reason and state.value in tr.reason


def test_the_table_covers_the_design_sketch() -> None:
    # IDLE -> ARMING -> HOLD <-> RUNNING <-> PAUSED -> STOPPING -> HOLD | SAFE_OFF; any -> ESTOP / FAULT
    path = [Event.ARM, Event.ARMED, Event.START, Event.PAUSE, Event.RESUME, Event.STOP, Event.STOPPED]
    m = RunStateMachine()
    seen = [m.state]
    for e in path:
        assert m.fire(e).accepted
        seen.append(m.state)
    assert seen == [RunState.IDLE, RunState.ARMING, RunState.HOLD, RunState.RUNNING, RunState.PAUSED,
                    RunState.RUNNING, RunState.STOPPING, RunState.HOLD]
    for s in RunState:
        assert TRANSITIONS[(s, Event.ESTOP)] is RunState.ESTOP
        assert TRANSITIONS[(s, Event.FAULT)] in LATCHED


@pytest.mark.parametrize("latched", sorted(LATCHED))
def test_latched_states_leave_only_by_reset(latched: RunState) -> None:
    exits = {e for (s, e), after in TRANSITIONS.items() if s is latched and after not in LATCHED}
    assert exits == {Event.RESET}


def test_reset_refused_while_a_cause_persists_then_accepted() -> None:
    m = RunStateMachine(RunState.RUNNING)
    m.fire(Event.FAULT, "position_rom")
    m.fire(Event.FAULT, "overspeed")
    assert m.causes == ["position_rom", "overspeed"]
    tr = m.fire(Event.RESET, persisting=("overspeed: elbow_flexion still at 4 rad/s",))
    assert not tr.accepted and m.state is RunState.FAULT
    assert "elbow_flexion still at 4 rad/s" in tr.reason
    tr = m.fire(Event.RESET)
    assert tr.accepted and m.state is RunState.SAFE_OFF and m.causes == []


def test_estop_dominates_fault() -> None:
    m = RunStateMachine(RunState.FAULT)
    assert m.fire(Event.ESTOP, "operator").after is RunState.ESTOP
    assert m.fire(Event.FAULT, "stale_state").after is RunState.ESTOP
    assert m.causes == ["operator", "stale_state"]
