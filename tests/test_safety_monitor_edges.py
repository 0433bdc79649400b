"""The monitors at their edges: sample timing, slow drifts, encoder quanta, glitches while stopping, pauses,
late cycles and drives leaving operation while a fault holds the arm. Same method as test_safety_monitors.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from safety_rig import (
    PERIOD,
    Q0,
    K,
    Rig,
    check_reaction,
    edit_from,
    resisted,
)

from exort.model import RobotModel
from hal.types import JointState, JointStatus
from safety.monitors import MonitorSettings
from safety.reactions import Cause, Reaction
from safety.state import Event, RunState


def test_torque_rate_is_judged_over_the_time_between_samples(robot: RobotModel) -> None:
    from safety.monitors import BackgroundFaults, Monitors

    rig = Rig(robot, arm=False)
    mon = Monitors(rig.limits, MonitorSettings(), PERIOD, BackgroundFaults())
    jump = mon.rate_jump[0]  # per control period
    s = rig.joints.read().copy()
    tau = np.zeros(5)

    def cycle(k: int, stamp_periods: int, step: float) -> bool:
        s.stamp_ns = round(stamp_periods * PERIOD * 1e9)
        s.q = s.q + 1e-6  # a live sensor
        mon.check_state(s)
        tau[0] += step
        return mon.check_command(k, tau, s.q, None)

    assert not cycle(0, 0, 100.0)  # the first controller cycle: no previous output, nothing to judge
    assert not cycle(1, 1, 0.9 * jump)
    assert cycle(2, 2, 1.1 * jump) and mon.hits[0].cause is Cause.TORQUE_RATE
    assert not cycle(3, 6, 3.9 * jump)  # after a skip-ahead of 4 periods the same change is no jump
    assert cycle(4, 7, 1.1 * jump)


def test_slow_push_out_of_range_is_caught_and_ratchets(robot: RobotModel) -> None:
    """Creeping out below the outward-velocity threshold still trips on leaving the range, and again
    each ROM_RATCHET further out; coming to rest outside does not (so a reset is possible)."""
    from safety.monitors import ROM_RATCHET

    rig = Rig(robot, arm=False)
    s = rig.joints.read().copy()
    hi = rig.limits.rom_hi[3]
    trips = []
    for k in range(400):  # 0.005 rad/s is far below rom_outward_velocity: a slow push
        s.stamp_ns = k * 1_000_000
        s.q = Q0.copy()
        s.q[3] = hi - 0.01 + 0.0002 * k
        s.dq = np.zeros(5)
        s.dq[3] = 0.005
        if rig.sup.monitors.check_state(s) and any(h.cause is Cause.POSITION_ROM for h in rig.sup.monitors.hits):
            trips.append(k)
    first = int(np.ceil(0.01 / 0.0002))
    assert trips[0] in (first, first + 1)
    assert len(trips) >= 2 and 0.0002 * (trips[1] - trips[0]) == pytest.approx(ROM_RATCHET, abs=0.0005)
    s.dq[3] = 0.0  # at rest outside: no trip, and no longer a present cause (a reset is possible)
    s.stamp_ns += 1_000_000
    rig.sup.monitors.check_state(s)
    assert all(h.cause is not Cause.POSITION_ROM for h in rig.sup.monitors.hits)
    assert Cause.POSITION_ROM not in rig.sup.monitors.present


@pytest.mark.parametrize("speedup", [1.0001, 1.01, 1.3, 2.0, 7.0])
def test_the_frozen_sensor_check_accepts_a_moving_encoder_up_to_its_quantum_limit(
        robot: RobotModel, speedup: float) -> None:
    """A sound encoder of quantum r on a joint moving at |q̇| = speedup × frozen_velocity repeats q at most
    ⌈r / (|q̇| dt)⌉ − 1 times in a row (``MonitorSettings.frozen_quantum_limit``): at r = the limit the check
    never trips; 1.5 × coarser, at a speed just above frozen_velocity, it reads the moving joint as frozen."""
    from exort.assembly.safety_config import joint_limits, load_safety
    from safety.monitors import BackgroundFaults, Monitors

    settings = MonitorSettings()
    limit = settings.frozen_quantum_limit(PERIOD)
    assert limit == pytest.approx(settings.stale_cycles * settings.frozen_velocity * PERIOD)
    v = speedup * settings.frozen_velocity

    def longest_stale_run(quantum: float) -> int:
        mon = Monitors(joint_limits(load_safety(), robot, None, None), settings, PERIOD, BackgroundFaults())
        dq = np.zeros(robot.n)
        dq[3] = v
        longest = 0
        for k in range(round(4 * quantum / (v * PERIOD)) + 50):  # a few quanta of travel
            q = Q0.copy()
            q[3] += 0.3 * quantum + v * k * PERIOD  # an arbitrary phase against the quantum's grid
            q = np.round(q / quantum) * quantum
            mon.check_state(JointState(q, dq.copy(), np.zeros(robot.n), np.zeros(robot.n), (k + 1) * 1_000_000,
                                       np.zeros(robot.n, dtype=np.uint32)))
            longest = max(longest, mon.stale_count)
        return longest

    assert longest_stale_run(limit) < settings.stale_cycles
    if speedup < 1.3:
        assert longest_stale_run(1.5 * limit) >= settings.stale_cycles


@pytest.mark.parametrize("glitch", [1e5, np.nan])
def test_a_velocity_glitch_while_a_stop_begins_is_a_fault_not_a_crash(robot: RobotModel, glitch: float) -> None:
    # one sample of absurd velocity (a wrong scale, a wrap-around): over-speed (stop1) begins a deceleration
    # from it; a NaN arrives with a pause request, which begins a stop before the monitors have run
    rig = Rig(robot)
    rig.run(K)
    at = rig.k

    def glitched(s: JointState) -> JointState:
        if rig.k == at:
            s = s.copy()
            s.dq[3] = glitch
        return s

    rig.read_hook = glitched
    if np.isnan(glitch):
        rig.sup.request("pause", "test")
    rig.run(400)
    cause, reaction = (Cause.OVERSPEED, Reaction.STOP1) if np.isfinite(glitch) else \
        (Cause.NONFINITE_STATE, Reaction.STOP0)
    rec = rig.first_fault(cause)
    assert rec.cycle == at and rec.reaction == reaction.value
    c = rig.history[at]
    assert c.state is RunState.FAULT and (c.brake or np.isfinite(c.command).all())
    assert rig.sup.state is RunState.FAULT and rig.history[-1].brake  # category 1 / 0: braked in the end


def test_saturation_counts_only_consecutive_controller_cycles_across_a_pause(robot: RobotModel) -> None:
    # saturating for less than the saturation time, then a pause: after the resume the count starts over
    # (0.2 s *in a row*), it does not carry the cycles from before the pause
    rig, _ = resisted(robot, 0)
    n = rig.sup.monitors.saturation_cycles
    peak = robot.torque_peak[0]
    hold = rig.pd_gravity(Q0)
    saturating = [True]

    def pull(t: float, s: JointState) -> np.ndarray:
        tau = hold(t, s)
        if saturating[0]:
            tau[0] = 1.5 * peak
        return tau

    rig.run(n // 2, pull)
    assert not rig.faults()
    rig.sup.request("pause", "test")
    rig.run(300, pull)
    assert rig.sup.state is RunState.PAUSED and not rig.faults()
    rig.sup.request("resume", "test")
    resumed = rig.k
    rig.run(2 * n, pull)
    rec = rig.first_fault(Cause.TORQUE_SATURATION)
    since = rig.history[resumed:rec.cycle + 1]
    assert all(c.tau_ctrl is not None and abs(c.tau_ctrl[0]) >= peak for c in since)  # every cycle since the resume
    check_reaction(rig, rec, resumed + n - 1, Reaction.STOP2)


def test_thermal_counts_the_time_a_late_cycle_held_the_command(robot: RobotModel) -> None:
    # the loop stalls while the limiter's last command is at peak: the drive holds that torque for the
    # whole gap, so the i²t rises by all of it and the fold-back trips in the first check after the gap
    rig, heavy = resisted(robot, 1, thermal_time=0.03)
    lim = rig.sup.limiter
    peak = robot.torque_peak[1]
    rig.run_until(lambda: bool(rig.history) and rig.history[-1].command[1] >= peak, 200, heavy)
    assert not rig.faults()
    stall = round(0.9 * float(lim.budget[1] / ((peak**2 - robot.torque_continuous[1] ** 2) * PERIOD)))
    late = rig.k
    rig.joints.stall(stall)  # the plant runs on with the last command held; the next cycle is late
    rig.overrun = lambda k: k == late
    rig.run(100, heavy)
    # the i²t of the written commands, each held until the next write, recomputed here
    held = np.full(len(rig.history), PERIOD)
    held[late - 1] += stall * PERIOD
    a = np.zeros(5)
    crossed = None
    for c, dt in zip(rig.history, held, strict=True):
        a = np.maximum(a + (c.command**2 - robot.torque_continuous**2) * dt, 0.0)
        if crossed is None and (a >= lim.budget).any():
            crossed = c.cycle
    assert crossed == late - 1  # the budget ran out while the stalled loop held that command
    rec = rig.first_fault(Cause.THERMAL)
    check_reaction(rig, rec, late, Reaction.STOP2)
    assert robot.joint_names[rec.joint] == "shoulder_abduction"


def test_a_drive_leaving_operation_while_a_fault_holds_the_arm_is_a_drive_fault(robot: RobotModel) -> None:
    """A FAULT's stop2 keeps writing torque (the deceleration, then the hold) until an operator reset: a drive
    that drops out of operation meanwhile no longer holds its joint, so it is a drive fault as in RUNNING,
    stop0 in the cycle whose state first shows it: the brakes engage on every joint."""
    rig = Rig(robot)
    rig.run(K)
    start = rig.k

    def raising(t: float, s: JointState) -> np.ndarray:
        raise RuntimeError("drill")

    rig.step(raising)
    assert rig.first_fault(Cause.CONTROLLER_EXCEPTION).reaction == Reaction.STOP2.value
    rig.run(400)  # the deceleration is over: the stop law holds the arm
    assert rig.sup.stop_law.settled and not rig.history[-1].brake
    dropout = rig.k

    def drop_out(s: JointState) -> None:
        s.status[3] |= JointStatus.NOT_ENABLED

    edit_from(rig, dropout, drop_out)
    rig.run(5)
    rec = rig.first_fault(Cause.DRIVE_FAULT)
    assert rec.cycle == dropout and rec.cycle > start
    assert robot.joint_names[rec.joint] == "elbow_flexion"
    assert "left operation while torque was being written" in rec.message(robot.joint_names)
    assert all(c.brake for c in rig.history if c.cycle >= dropout)


@pytest.mark.parametrize("reaction", ["stop2", "stop1"])
def test_a_drive_not_following_is_its_own_cause_stop0_in_that_cycle(robot: RobotModel, reaction: str) -> None:
    """NOT_FOLLOWING (an enabled drive whose statusword lost bit 12 or 4) is cause ``not_following``, not
    ``drive_fault``: stop0 in the cycle whose state first shows it, a config may choose nothing else, and a
    reset is refused naming the joint while the flag holds, accepted once it is gone."""
    with pytest.raises(ValueError, match="not allowed for not_following"):
        Rig(robot, reactions={Cause.NOT_FOLLOWING: Reaction(reaction)})
    rig = Rig(robot)
    start = rig.k + K
    held = [True]

    def not_following(s: JointState) -> None:
        if held[0]:
            s.status[1] |= JointStatus.NOT_FOLLOWING

    edit_from(rig, start, not_following)
    rig.run(K + 10)
    rec = rig.first_fault(Cause.NOT_FOLLOWING)
    check_reaction(rig, rec, start, Reaction.STOP0)
    assert not rig.faults(Cause.DRIVE_FAULT) and len(rig.faults()) == 1
    assert robot.joint_names[rec.joint] == "shoulder_abduction"
    assert rec.message(robot.joint_names).startswith("shoulder_abduction: the drive is enabled but does not follow")
    refused = rig.sup.fire(Event.RESET, "test")
    assert not refused.accepted and "not_following: shoulder_abduction's drive" in refused.reason, refused.reason
    held[0] = False
    rig.run(2)
    assert rig.sup.fire(Event.RESET, "test").accepted
