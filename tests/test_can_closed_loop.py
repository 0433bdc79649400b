"""Closed loop over CAN: the default therapy session with ADTSMC in CST on emulated drives, against the
direct simulator backend at the same rate (both lockstep, same plant, same start).

The CAN side runs the full process image at 400 Hz (``exo5_vcan_400hz_full``: the drive's own velocity,
event-driven RPDOs) on python-can's virtual bus with the emulator on the SYNC clock, pumped inside the
master's sends, both on one simulated time. Criterion (issue 6):
the RMS tracking error over the run, of the worst joint, within 1.5× the simulator's.
"""

from __future__ import annotations

import numpy as np
import pytest

from drivers.can_motor.emulator import build_emulator
from drivers.can_motor.master import CanMotorInterface
from drivers.can_motor.timebase import SimulatedTime
from drivers.sim_backend.build import make_plant
from drivers.sim_backend.driver import SimJointInterface
from exort.assembly.deploy_config import load_deploy
from exort.controllers import make_controller
from exort.loop.control_loop import ControlLoop
from exort.loop.scheduler import Scheduler, SchedulerConfig
from exort.model import RobotModel
from exort.paths import CONFIG_DIR
from exort.trajectory.patient import load_patient
from exort.trajectory.session import SessionReference, load_session
from hal.interface import JointInterface
from safety.pass_through import PassThroughSupervisor

CONFIG = CONFIG_DIR / "deploy" / "exo5_vcan_400hz_full.yaml"


def run_session(robot: RobotModel, joints: JointInterface, rate: float, cycles: int | None) -> tuple[str, np.ndarray]:
    session = load_session("shoulder_flexion", load_patient("default", robot), rate_hz=rate)
    scheduler = Scheduler(SchedulerConfig(rate, "lockstep", 0.0))
    loop = ControlLoop(joints, make_controller("adtsmc_exp", robot), SessionReference(session),
                       PassThroughSupervisor(robot.torque_peak), robot, scheduler)
    outcome = loop.run(max_cycles=cycles)
    return outcome, loop.totals.rms_e.copy()


def compare(robot: RobotModel, cycles: int | None, channel: str) -> tuple[np.ndarray, np.ndarray, dict[str, object]]:
    cfg = load_deploy(CONFIG, joint_names=robot.joint_names).replace_bus(interface="virtual", channel=channel)
    rest = load_patient("default", robot).rest
    sim = SimJointInterface(make_plant(robot), robot.joint_names, period_s=cfg.period_s, clock="lockstep", q0=rest)
    sim.configure()
    out_sim, rms_sim = run_session(robot, sim, cfg.rate_hz, cycles)
    sim.shutdown()
    clock = SimulatedTime()  # the drives and the master in lockstep, every timeout and heartbeat on this time
    emu = build_emulator(cfg, make_plant(robot), clock="sync", q0=rest, timebase=clock).start(thread=False)
    bus = emu.master_bus()
    can_joints = CanMotorInterface(cfg, robot.joint_names, clock="lockstep", bus=bus, timebase=clock)
    try:
        can_joints.configure()
        out_can, rms_can = run_session(robot, can_joints, cfg.rate_hz, cycles)
        summary = can_joints.summary()
    finally:
        can_joints.shutdown()
        bus.shutdown()
        emu.stop()
    assert emu.error is None
    assert out_sim == out_can, (out_sim, out_can)
    return rms_sim, rms_can, summary


def check(rms_sim: np.ndarray, rms_can: np.ndarray, summary: dict[str, object]) -> None:
    assert np.isfinite(rms_can).all()
    assert rms_can.max() <= 1.5 * rms_sim.max(), (np.degrees(rms_sim), np.degrees(rms_can))
    assert summary["malformed_frames"] == 0 and summary["bus_state"] == "ACTIVE"
    assert summary["missed_tpdos"] == 0 and summary["events"] == [], summary


def test_adtsmc_over_can_tracks_like_the_simulator(robot: RobotModel) -> None:
    rms_sim, rms_can, summary = compare(robot, 4800, "closed-loop")  # the first 12 s of the session
    check(rms_sim, rms_can, summary)


@pytest.mark.slow
def test_adtsmc_over_can_whole_default_session(robot: RobotModel) -> None:
    rms_sim, rms_can, summary = compare(robot, None, "closed-loop-full")
    check(rms_sim, rms_can, summary)
