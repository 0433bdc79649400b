"""One test per monitor: the fault is detected in the cycle whose data first shows it, the reaction's
command is written in that same cycle, and the final state and the event log are right.

Each test runs the supervisor in the loop of ``safety.verdict`` on the lockstep simulator
(``safety_rig.Rig``), keeps the measured data of every cycle, and finds the first faulty cycle from that
data independently of the monitors.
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
    check_streak_fault,
    edit_from,
    first,
    hold_edited_from,
    resisted,
)

from exort.model import RobotModel
from hal.types import JointState, JointStatus
from safety.monitors import MonitorSettings
from safety.reactions import Cause, Reaction
from safety.state import Event, RunState


def test_position_outside_range_of_motion_moving_out(robot: RobotModel) -> None:
    q0 = Q0.copy()
    q0[3] = 2.1  # elbow, 0.15 rad inside its upper trip point 2.2 + 0.05
    push = np.zeros(5)
    push[3] = 3.0
    rig = Rig(robot, q0=q0, joint_torque=lambda t: push if 0.05 <= t < 0.35 else np.zeros(5))
    kp = np.array([200.0, 200, 60, 5, 10])  # the elbow compliant (kp 5): the push moves it

    def weak(t: float, s: JointState) -> np.ndarray:
        return np.asarray(robot.gravity(s.q) - kp * (s.q - q0) - 0.1 * kp * s.dq)

    rig.run(600, weak)
    hi = rig.limits.rom_hi[3]
    shown = first([c.cycle for c in rig.history if c.q[3] > hi and c.dq[3] > 0.02])
    rec = rig.first_fault(Cause.POSITION_ROM)
    check_reaction(rig, rec, shown, Reaction.STOP2)
    assert rig.robot.joint_names[rec.joint] == "elbow_flexion" and rec.value > rec.limit == pytest.approx(hi)
    assert "range of motion" in rec.message(robot.joint_names)
    # category 2: at rest and held (not dropped) at the end, still FAULT
    assert rig.sup.state is RunState.FAULT and abs(rig.history[-1].dq[3]) < 0.01
    assert not rig.history[-1].brake


def test_position_outside_mechanical_limits_encoder_offset(robot: RobotModel) -> None:
    rig = Rig(robot)
    offset = np.zeros(5)
    start = rig.k + K

    def encoder(s: JointState) -> JointState:
        if rig.k >= start:
            s = s.copy()
            s.q += offset
        return s

    offset[3] = 2.0  # elbow reads 3.0 rad, its mechanical limit is 2.53
    rig.read_hook = encoder
    rig.run(K + 400)
    rec = rig.first_fault(Cause.POSITION_LIMIT)
    check_reaction(rig, rec, start, Reaction.STOP1)
    assert rec.limit == pytest.approx(robot.position_limits[3, 1])
    # category 1: after the deceleration the brakes are on and the torque is zero
    assert rig.history[-1].brake and (rig.history[-1].command == 0).all()
    # the cause persists (still outside): reset refused, naming it; once the reading is right: accepted
    refused = rig.sup.fire(Event.RESET, "test")
    assert not refused.accepted and "elbow_flexion" in refused.reason and "mechanical" in refused.reason
    offset[:] = 0.0
    rig.run(2)
    assert rig.sup.fire(Event.RESET, "test").accepted and rig.sup.state is RunState.SAFE_OFF


def test_overspeed(robot: RobotModel) -> None:
    rig = Rig(robot)
    start = rig.k + K

    def runaway(tau: np.ndarray) -> None:  # forearm torque ramping up (below the jump threshold)
        tau[4] = min(0.5 * (rig.k - start + 1), 8.0)

    rig.run(K + 400, hold_edited_from(rig, start, runaway))
    vmax = robot.velocity_limit[4]
    shown = first([c.cycle for c in rig.history if abs(c.dq[4]) > vmax])
    rec = rig.first_fault(Cause.OVERSPEED)
    check_reaction(rig, rec, shown, Reaction.STOP1)
    assert rec.value > vmax and rec.limit == vmax
    assert rig.history[-1].brake and abs(rig.history[-1].dq[4]) == 0.0


def test_torque_saturation_sustained_against_a_resisting_patient(robot: RobotModel) -> None:
    rig, stiff = resisted(robot, 0)
    rig.run(600, stiff)
    peak = robot.torque_peak[0]
    sat = [c.cycle for c in rig.history if c.tau_ctrl is not None and abs(c.tau_ctrl[0]) >= peak]
    n = rig.sup.monitors.saturation_cycles
    assert n == round(0.2 / PERIOD)
    assert sat[n - 1] - sat[0] == n - 1  # consecutive
    rec = check_streak_fault(rig, Cause.TORQUE_SATURATION, sat[0], n, Reaction.STOP2)
    assert "patient resisting" in rec.message(robot.joint_names)


def test_torque_rate_jump(robot: RobotModel) -> None:
    rig = Rig(robot)
    start = rig.k + K

    def step(tau: np.ndarray) -> None:
        tau[1] += 20.0  # 20 N·m in one cycle = 20000 N·m/s against a 2000 N·m/s limit

    rig.run(K + 100, hold_edited_from(rig, start, step))
    rec = rig.first_fault(Cause.TORQUE_RATE)
    check_reaction(rig, rec, start, Reaction.STOP2)
    assert rec.value > 2 * robot.torque_rate_limit[1] and rec.limit == pytest.approx(2 * robot.torque_rate_limit[1])


def test_nonfinite_state(robot: RobotModel) -> None:
    rig = Rig(robot)
    start = rig.k + K

    def broken(s: JointState) -> None:
        s.dq[2] = np.nan

    edit_from(rig, start, broken)
    rig.run(K + 10)
    rec = rig.first_fault(Cause.NONFINITE_STATE)
    check_reaction(rig, rec, start, Reaction.STOP0)
    assert robot.joint_names[rec.joint] == "shoulder_rotation"
    assert all(c.brake for c in rig.history[start:])


def test_nonfinite_command(robot: RobotModel) -> None:
    rig = Rig(robot)
    start = rig.k + K

    def nan(tau: np.ndarray) -> None:
        tau[0] = np.nan

    rig.run(K + 1000, hold_edited_from(rig, start, nan))
    rec = rig.first_fault(Cause.NONFINITE_COMMAND)
    check_reaction(rig, rec, start, Reaction.STOP2)
    assert np.isfinite(rig.history[start].command).all()
    # held, not dropped: the arm stays where it was
    assert np.abs(rig.history[-1].q - rig.history[start].q).max() < 0.01


def test_tracking_error(robot: RobotModel) -> None:
    rig = Rig(robot)
    start = rig.k + K
    q_ref = Q0.copy()
    for _ in range(K + 100):
        if rig.k == start:
            q_ref[2] += 0.3  # the reference runs away from the arm (the controller follows Q0)
        rig.step(None, q_ref)
    rec = rig.first_fault(Cause.TRACKING_ERROR)
    check_reaction(rig, rec, start, Reaction.STOP2)
    assert rec.value == pytest.approx(rig.history[start].q[2] - q_ref[2]) and rec.limit == 0.2


def test_stale_state_repeated_stamp(robot: RobotModel) -> None:
    rig = Rig(robot)
    start = rig.k + K
    frozen: list[JointState] = []

    def freeze(s: JointState) -> JointState:
        if rig.k >= start - 1:
            if not frozen:
                frozen.append(s.copy())
            return frozen[0]
        return s

    rig.read_hook = freeze
    rig.run(K + 20)
    check_streak_fault(rig, Cause.STALE_STATE, start, MonitorSettings().stale_cycles, Reaction.STOP0)


def test_stale_state_frozen_sensor_while_moving(robot: RobotModel) -> None:
    rig = Rig(robot)
    start = rig.k + K
    begun = rig.k

    def move(t: float, s: JointState) -> np.ndarray:  # a ramp on the elbow, so the joints have velocity
        target = Q0.copy()
        target[3] += 1.0 * (rig.k - begun) * PERIOD
        return rig.pd_gravity(target)(t, s)

    last: list[JointState] = []

    def freeze(s: JointState) -> JointState:  # the encoder repeats q, q̇ while the stamp advances
        if rig.k >= start and last:
            frozen = last[0].copy()
            frozen.stamp_ns = s.stamp_ns
            return frozen
        last[:] = [s.copy()]
        return s

    rig.read_hook = freeze
    rig.run(K + 20, move)
    assert abs(rig.history[start].dq[3]) > 0.05
    check_streak_fault(rig, Cause.STALE_STATE, start, MonitorSettings().stale_cycles, Reaction.STOP0)


def test_stale_state_one_joint_frozen_while_the_others_move(robot: RobotModel) -> None:
    """A drive that keeps sending its PDO with one joint's position stuck sets no STALE flag, and the other
    joints' q still change: the frozen-sensor check is per joint, so the elbow alone trips it, after
    ``stale_cycles`` repeats, naming the elbow."""
    rig = Rig(robot)
    start = rig.k + K
    begun = rig.k

    def move(t: float, s: JointState) -> np.ndarray:  # ramps on the elbow and the shoulder
        target = Q0.copy()
        target[[1, 3]] += 1.0 * (rig.k - begun) * PERIOD
        return rig.pd_gravity(target)(t, s)

    stuck: list[float] = []

    def freeze_elbow(s: JointState) -> JointState:  # the elbow's encoder repeats its q, its q̇ still moves
        if rig.k >= start - 1:
            if not stuck:
                stuck.append(float(s.q[3]))
            s = s.copy()
            s.q[3] = stuck[0]
        return s

    rig.read_hook = freeze_elbow
    rig.run(K + 20, move)
    assert abs(rig.history[start].dq[3]) > MonitorSettings().frozen_velocity
    assert rig.history[start].q[1] != rig.history[start - 1].q[1]  # the shoulder still moves
    rec = check_streak_fault(rig, Cause.STALE_STATE, start, MonitorSettings().stale_cycles, Reaction.STOP0)
    assert robot.joint_names[rec.joint] == "elbow_flexion"
    assert rec.message(robot.joint_names).startswith("elbow_flexion: the joint state repeated for 3 cycles")


def test_frozen_streaks_of_different_joints_do_not_add_up(robot: RobotModel) -> None:
    """Two sound encoders at their quantum limit, out of phase: each joint's q steps every ``stale_cycles``
    samples (``stale_cycles`` − 1 repeats in a row), so in every cycle one of them repeats. That is no frozen
    sensor: each joint's streak is its own, and none reaches ``stale_cycles``."""
    from exort.assembly.safety_config import joint_limits, load_safety
    from safety.monitors import BackgroundFaults, Monitors

    settings = MonitorSettings()
    mon = Monitors(joint_limits(load_safety(), robot, None, None), settings, PERIOD, BackgroundFaults())
    dq = np.full(robot.n, 2 * settings.frozen_velocity)
    longest, step = 0, settings.stale_cycles
    for k in range(40):
        q = Q0 + dq * k * PERIOD
        for j in (0, 1):  # a staircase of the same mean speed, joint 1 one sample ahead of joint 0
            q[j] = Q0[j] + dq[j] * PERIOD * step * ((k + j) // step)
        mon.check_state(JointState(q, dq.copy(), np.zeros(robot.n), np.zeros(robot.n), (k + 1) * 1_000_000,
                                   np.zeros(robot.n, dtype=np.uint32)))
        longest = max(longest, mon.stale_count)
    assert longest == settings.stale_cycles - 1


def test_overrun_streak(robot: RobotModel) -> None:
    rig = Rig(robot)
    start = rig.k + K
    rig.overrun = lambda k: k >= start or k == start - 5  # one isolated late cycle, then a streak
    rig.run(K + 400)
    check_streak_fault(rig, Cause.OVERRUN_STREAK, start, MonitorSettings().overrun_streak, Reaction.STOP1)


def test_background_thread_exception(robot: RobotModel) -> None:
    rig = Rig(robot)
    rig.run(K)
    stored_at = rig.k  # stored between cycles: the next check shows it
    rig.sup.background.store("telemetry writer", OSError("disk full"))
    rig.run(300)
    rec = rig.first_fault(Cause.BACKGROUND_EXCEPTION)
    check_reaction(rig, rec, stored_at, Reaction.STOP2)
    assert "disk full" in rec.message(robot.joint_names)
    refused = rig.sup.fire(Event.RESET, "test")
    assert not refused.accepted and "telemetry writer" in refused.reason


def test_controller_exception(robot: RobotModel) -> None:
    rig = Rig(robot)
    hold = rig.pd_gravity(Q0)
    start = rig.k + K

    def raising(t: float, s: JointState) -> np.ndarray:
        if rig.k >= start:
            raise ZeroDivisionError("float division by zero")
        return hold(t, s)

    rig.run(K + 10, raising)
    rec = rig.first_fault(Cause.CONTROLLER_EXCEPTION)
    check_reaction(rig, rec, start, Reaction.STOP2)
    assert "ZeroDivisionError" in rec.message(robot.joint_names)


def test_drive_fault_flag(robot: RobotModel) -> None:
    rig = Rig(robot)
    start = rig.k + K

    def fault(s: JointState) -> None:
        s.status[1] |= JointStatus.DRIVE_FAULT

    edit_from(rig, start, fault)
    rig.run(K + 5)
    rec = rig.first_fault(Cause.DRIVE_FAULT)
    check_reaction(rig, rec, start, Reaction.STOP0)
    assert robot.joint_names[rec.joint] == "shoulder_abduction"


@pytest.mark.parametrize("flag", [JointStatus.NOT_ENABLED, JointStatus.BRAKE_ENGAGED])
def test_a_drive_leaving_operation_under_control_is_a_drive_fault(robot: RobotModel, flag: JointStatus) -> None:
    """A drive that drops out of operation while torque is written (it quick-stopped on its own, its
    STO opened) no longer gets the command, and the controller would integrate against a braked joint: a
    drive fault, stop0, in the cycle whose state first shows it. A stop that brakes the joints is not."""
    rig = Rig(robot)
    start = rig.k + K

    def drop_out(s: JointState) -> None:
        s.status[3] |= flag

    edit_from(rig, start, drop_out)
    rig.run(K + 5)
    rec = rig.first_fault(Cause.DRIVE_FAULT)
    check_reaction(rig, rec, start, Reaction.STOP0)
    assert robot.joint_names[rec.joint] == "elbow_flexion"
    assert "left operation while torque was being written" in rec.message(robot.joint_names)
    # after that stop0 the brakes are the command: the flags are expected, and a reset is not refused for them
    assert not rig.sup.monitors.expect_powered
    assert not [c for c in rig.sup.persisting() if c.startswith("drive_fault")]


def test_thermal_budget(robot: RobotModel) -> None:
    # 30 ms at peak from cold: the i²t fold-back comes long before the 0.2 s saturation monitor
    rig, heavy = resisted(robot, 1, thermal_time=0.03)
    lim = rig.sup.limiter
    rig.run(400, heavy)
    # the i²t of the written commands, recomputed here
    a = np.zeros(5)
    crossed = None
    for c in rig.history:
        a = np.maximum(a + (c.command**2 - robot.torque_continuous**2) * PERIOD, 0.0)
        if crossed is None and (a >= lim.budget).any():
            crossed = c.cycle
    assert crossed is not None
    rec = rig.first_fault(Cause.THERMAL)
    check_reaction(rig, rec, crossed + 1, Reaction.STOP2)  # found by the check after that write
    assert robot.joint_names[rec.joint] == "shoulder_abduction"


def test_estop_request(robot: RobotModel) -> None:
    rig = Rig(robot)
    rig.run(K)
    at = rig.k
    rig.sup.request("estop", "test")
    rig.run(10)
    rec = rig.first_fault(Cause.ESTOP)
    assert rec.cycle == at and rig.history[at].brake and rig.sup.state is RunState.ESTOP
