"""The stall monitor: a late cycle whose state comes ``stall_periods`` control periods or more after the last
one is a ``stall``, detected in that cycle, with the reaction the safety config gives it; a shorter gap is an
overrun the loop rides through. Lockstep: ``SimJointInterface.stall`` runs the plant on with the command held.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from safety_rig import PERIOD, Q0, K, Rig, check_reaction, make_limits

from exort.model import RobotModel
from hal.types import JointState
from safety.monitors import BackgroundFaults, Monitors, MonitorSettings
from safety.reactions import Cause, Reaction


def stalled_rig(robot: RobotModel, gap: int, **kw: object) -> tuple[Rig, int]:
    """A rig holding its pose whose cycle ``late`` comes ``gap`` periods after the one before it."""
    rig = Rig(robot, **kw)  # type: ignore[arg-type]
    rig.run(K)
    late = rig.k
    rig.joints.stall(gap - 1)  # the plant runs on with the last command held; one more period in the write
    rig.overrun = lambda k: k == late
    rig.run(400)
    return rig, late


def test_a_gap_of_the_stall_limit_is_a_stall_in_that_cycle(robot: RobotModel) -> None:
    limit = MonitorSettings().stall_periods
    rig, late = stalled_rig(robot, limit)
    rec = rig.first_fault(Cause.STALL)
    check_reaction(rig, rec, late, Reaction.STOP1)
    assert [r.cause for r in rig.faults()] == ["stall"]  # the stall, not what a stall might look like
    assert rec.value == np.float64(limit * PERIOD) and rec.limit == limit * PERIOD
    message = rec.message(robot.joint_names)
    assert message.startswith(f"the control loop stalled for {limit * PERIOD:.4g} s between two states"), message
    assert rig.history[-1].brake  # category 1: decelerated, then the brakes


def test_the_stall_reaction_comes_from_the_config(robot: RobotModel) -> None:
    rig, late = stalled_rig(robot, 3 * MonitorSettings().stall_periods, reactions={Cause.STALL: Reaction.STOP2})
    check_reaction(rig, rig.first_fault(Cause.STALL), late, Reaction.STOP2)
    assert not rig.history[-1].brake and abs(rig.history[-1].dq).max() < 0.01  # held at rest


def test_a_gap_below_the_stall_limit_is_ridden_through(robot: RobotModel) -> None:
    rig, late = stalled_rig(robot, MonitorSettings().stall_periods - 1)
    assert not rig.faults()
    assert rig.sup.monitors.elapsed_periods == 1.0 and rig.history[late].tau_ctrl is not None


def _state(robot: RobotModel, stamp_periods: int) -> JointState:
    s = JointState.zeros(robot.n)
    s.q = Q0 + 1e-6 * stamp_periods  # inside the range, a live sensor
    s.stamp_ns = round(stamp_periods * PERIOD * 1e9)
    return s


@settings(max_examples=60, deadline=None)
@given(limit=st.integers(2, 2000), gap=st.integers(1, 6000), late=st.booleans())
def test_a_stall_is_a_late_gap_of_at_least_the_limit(robot: RobotModel, limit: int, gap: int, late: bool) -> None:
    mon = Monitors(make_limits(robot), MonitorSettings(stall_periods=limit), PERIOD, BackgroundFaults())
    assert not mon.check_state(_state(robot, 0))
    mon.check_state(_state(robot, gap), overrun=late)
    stalls = [h for h in mon.hits if h.cause is Cause.STALL]
    # a gap after repeated stamps on time (late False) is the sensor's: stale_state, never a stall
    assert bool(stalls) == (late and gap >= limit), (limit, gap, late, mon.hits)
    assert Cause.STALL not in mon.present  # an event, not a condition: it never refuses a reset
    if stalls:
        assert stalls[0].value == gap * PERIOD or abs(stalls[0].value - gap * PERIOD) < 1e-9
