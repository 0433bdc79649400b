"""The emulated drive on its own (no bus): power state machine options, modes' loops and PDO rules."""

from __future__ import annotations

import pytest

from drivers.can_motor import objects as ob
from drivers.can_motor.cia402 import State
from drivers.can_motor.config import DEFAULT_EDS
from drivers.can_motor.emulator import DriveTuning, EmulatedDrive, Fault
from drivers.can_motor.objects import NmtCommand, NmtState
from drivers.can_motor.units import JointScaling

SCALING = JointScaling(counts_per_rev=16384, gear_ratio=100, rated_torque=0.25, torque_constant=0.05)


class Sink:
    def __init__(self) -> None:
        self.frames: list[tuple[int, bytes]] = []

    def send_message(self, can_id: int, data: bytes | bytearray) -> None:
        self.frames.append((can_id, bytes(data)))


def enabled_drive(quick_stop_option: int = 2, fault_reaction: int = 0) -> EmulatedDrive:
    d = EmulatedDrive(1, 0, SCALING, DriveTuning.for_inertia(0.1), DEFAULT_EDS, Sink())
    d.boot_up()
    d.on_nmt(NmtCommand.START, 0.0)
    d.write_value(ob.MODES_OF_OPERATION, 0, 10)
    d.write_value(ob.QUICK_STOP_OPTION, 0, quick_stop_option)
    d.write_value(ob.FAULT_REACTION_OPTION, 0, fault_reaction)
    d.write_value(ob.QUICK_STOP_DECELERATION, 0, round(10.0 / SCALING.rad_per_count))  # 10 rad/s²
    for cw in (0x06, 0x07, 0x0F):
        d.write_value(ob.CONTROLWORD, 0, cw)
    assert d.state is State.OPERATION_ENABLED
    return d


def ramp(d: EmulatedDrive, v0: float, seconds: float, dt: float = 1e-3) -> list[State]:
    """Run the drive's loops against a unit-inertia joint starting at v0 [rad/s]."""
    q, v, states = 0.0, v0, []
    d.set_measurement(q, v)
    for _ in range(round(seconds / dt)):
        tau = d.motor_torque(q, v, dt)
        v += tau / 0.1 * dt
        q += v * dt
        states.append(d.state)
    return states


@pytest.mark.parametrize(("option", "final"), [(2, State.SWITCH_ON_DISABLED), (6, State.QUICK_STOP_ACTIVE)])
def test_quick_stop_ramps_down_then_follows_its_option(option: int, final: State) -> None:
    d = enabled_drive(quick_stop_option=option)
    d.set_measurement(0.0, 2.0)
    d.write_value(ob.CONTROLWORD, 0, 0x02)
    assert d.state is State.QUICK_STOP_ACTIVE and d.power_on
    # CiA 402 QUICK STOP ACTIVE: xxxx xxxx x00x 0111, with bit 4 (voltage enabled: the power stage is on on its
    # ramp) and bit 9 (remote)
    assert d.statusword() == 0x0217
    states = ramp(d, 2.0, 0.5)  # 2 rad/s at 10 rad/s² takes 0.2 s
    assert states[50] is State.QUICK_STOP_ACTIVE  # still decelerating after 50 ms
    assert states[-1] is final
    if option == 6:  # options 5-8 stay in QUICK STOP ACTIVE and may go back (transition 16)
        d.write_value(ob.CONTROLWORD, 0, 0x0F)
        assert d.state is State.OPERATION_ENABLED
    else:
        assert not d.power_on  # brake engaged


def test_quick_stop_option_0_disables_at_once() -> None:
    d = enabled_drive(quick_stop_option=0)
    d.write_value(ob.CONTROLWORD, 0, 0x02)
    assert d.state is State.SWITCH_ON_DISABLED and not d.power_on


@pytest.mark.parametrize(("option", "ramps"), [(0, False), (2, True)])
def test_fault_reaction_option(option: int, ramps: bool) -> None:
    d = enabled_drive(fault_reaction=option)
    d.set_measurement(0.0, 1.0)
    frames = d.inject(Fault.OVER_CURRENT)
    assert frames == [(0x081, bytes([0x10, 0x23, 0x03, 0, 0, 0, 0, 0]))]
    assert d.state is (State.FAULT_REACTION_ACTIVE if ramps else State.FAULT)
    if ramps:
        states = ramp(d, 1.0, 0.5)
        assert states[10] is State.FAULT_REACTION_ACTIVE and states[-1] is State.FAULT  # transition 14
    assert d.statusword() & 0x4F == 0x08
    assert d.values[(ob.ERROR_CODE, 0)] == 0x2310


def test_leaving_operational_quick_stops() -> None:
    d = enabled_drive()
    d.on_nmt(NmtCommand.ENTER_PRE_OPERATIONAL, 0.0)
    assert d.nmt is NmtState.PRE_OPERATIONAL and d.state is State.QUICK_STOP_ACTIVE


def test_torque_limit_and_internal_limit_bit() -> None:
    d = enabled_drive()
    d.write_value(ob.MAX_TORQUE, 0, 400)  # 400 ‰ = 10 N·m at the joint
    d.target_applied[ob.TARGET_TORQUE] = 2000  # asks for 50 N·m
    assert d.motor_torque(0.0, 0.0, 1e-3) == pytest.approx(10.0)
    assert d.statusword() & (1 << 11)


def test_heartbeat_consumer_reaction_once_per_loss() -> None:
    d = enabled_drive()
    d.write_value(ob.CONSUMER_HEARTBEAT, 1, 0x7F << 16 | 100)
    d.build_pdos()
    assert d.check_master(10.0) == []  # monitoring starts with the first heartbeat
    d.on_master_heartbeat(10.0)
    assert d.check_master(10.09) == []
    frames = d.check_master(10.11)
    assert frames == [(0x081, bytes([0x30, 0x81, 0x11, 0, 0, 0, 0, 0]))]  # 0x8130, generic + communication
    assert d.state is State.QUICK_STOP_ACTIVE  # 0x6007 = 3
    assert d.check_master(10.5) == []  # once
    d.on_master_heartbeat(10.6)  # the master is back: the heartbeat error is gone (CiA 301 EMCY reset)
    assert d.pending_frames == [(0x081, bytes(8))]  # 0x0000, error register clear
    assert d.state is State.QUICK_STOP_ACTIVE  # the reaction stands: the master re-enables, or not
    d.pending_frames.clear()
    d.on_master_heartbeat(10.7)
    assert d.pending_frames == []  # once per loss
