"""The protocol over real SocketCAN: ``exort emulate`` as a separate process on vcan0, the driver here.

Marked ``socketcan``: run inside the throwaway VM by ``scripts/vcan_vm.sh`` (these machines' kernel has
no SocketCAN). Skipped where there is no vcan0. No timing assertions: under the VM's TCG emulation a
round trip takes about 0.5 ms, so the emulator runs on the SYNC clock and the deadline is generous.
"""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from can_rig import (
    check_drive_fault_session,
    low_rate_profile,
    operate,
    run_arguments,
    session_config,
    session_diagnosis,
)

from drivers.can_motor.cia402 import State
from drivers.can_motor.master import CanMotorInterface
from exort.assembly.deploy_config import load_deploy
from exort.model import RobotModel
from exort.paths import CONFIG_DIR
from hal.types import JointCommand, JointStatus

CHANNEL = os.environ.get("EXORT_VCAN", "vcan0")
ROOT = Path(__file__).resolve().parent.parent
CONFIG = CONFIG_DIR / "deploy" / "exo5_vcan_500hz.yaml"
#: exort run in real time: TCG runs Python ~40x slower (can_rig.low_rate_profile); at 5 Hz cycles run late
#: now and then, and the supervisor rightly refuses a reset during a streak of late cycles
RUN_RATE_HZ = 3.0
#: the emulator's plant sub-steps. The emulator integrates a period once its RPDOs are in, so no TPDO comes
#: late as long as that integration, the master's own cycle and the SYNC's handling fit in one period. With
#: the brakes engaged (the enable sequence, and after the stop) a plant sub-step costs ~3x a free one (~30 us
#: native, ~100x that under TCG): at 250 Hz a braked period takes ~0.6 of the 333 ms period in the VM, and with
#: the master's cycle it does not fit, so TPDOs come late cycle after cycle; 100 Hz halves it (native: 1.9 ms
#: per braked period at 250 Hz, 1.1 ms at 100 Hz). The arm is still resolved (an in-process run of this session at 3 Hz
#: with a 100 Hz plant passes check_drive_fault_session); the forearm's Coulomb friction chatters at rest.
PLANT_RATE_HZ = 100.0
#: the fault, after the first SYNC on the emulator's SYNC clock (so however long exort run takes to start its
#: workers between bring-up and activation): bring-up's 2 SYNCs, the enable sequence (3 transitions) and
#: ARMING (max(3, rate) cycles, low_rate_profile) come first; then as many cycles of RUNNING again
FAULT_AT_S = 2 * (2 + 3 + max(3, round(RUN_RATE_HZ))) / RUN_RATE_HZ

#: the bring-up test's fault, in SYNCs after the first (the emulator's --clock sync counts fault times in
#: SYNC periods): after the enable sequence and some cyclic exchange
FAULT_AT_SYNC = 50

pytestmark = [
    pytest.mark.socketcan,
    pytest.mark.skipif(not Path(f"/sys/class/net/{CHANNEL}").exists(),
                       reason=f"no SocketCAN interface {CHANNEL} here (run scripts/vcan_vm.sh)"),
]


def start_emulate(config: Path, *extra: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "exort", "emulate", str(config), "--channel", CHANNEL, "--clock", "sync", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
    )
    assert proc.stdout is not None
    banner = proc.stdout.readline()  # printed once the drives have booted
    assert "CiA-402 drives" in banner, banner
    return proc


@pytest.fixture
def emulate() -> Iterator[subprocess.Popen[str]]:
    proc = start_emulate(CONFIG, "--fault", f"4:overcurrent@{FAULT_AT_SYNC * load_deploy(CONFIG).period_s:g}")
    try:
        yield proc
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_closed_loop_over_vcan(robot: RobotModel) -> None:
    """The closed-loop comparison of test_can_closed_loop.py, with the drives in another process."""
    from test_can_closed_loop import CONFIG as FULL
    from test_can_closed_loop import run_session

    from drivers.sim_backend.build import make_plant
    from drivers.sim_backend.driver import SimJointInterface
    from exort.trajectory.patient import load_patient

    cycles = 800  # 2 s of the session: TCG is slow
    cfg = load_deploy(FULL, joint_names=robot.joint_names)
    # enable_step also bounds the shutdown's wait for the quick stops to end (on the host's clock): under TCG
    # the emulator integrates a SYNC's period in tens of ms, so 2 s of it may hold too little of the ramp
    cfg = replace(cfg.replace_bus(channel=CHANNEL),
                  timeouts=replace(cfg.timeouts, sdo=1.0, boot=10.0, nmt_start=5.0, enable_step=10.0),
                  master=replace(cfg.master, drive_consumer_ms=5000),
                  drives=tuple(replace(d, heartbeat_timeout_ms=5000) for d in cfg.drives))
    rest = load_patient("default", robot).rest
    sim = SimJointInterface(make_plant(robot), robot.joint_names, period_s=cfg.period_s, clock="lockstep", q0=rest)
    sim.configure()
    _, rms_sim = run_session(robot, sim, cfg.rate_hz, cycles)
    proc = start_emulate(FULL)
    drv = CanMotorInterface(cfg, robot.joint_names, clock="lockstep", deadline_s=2.0)  # lockstep: only liveness
    try:
        drv.configure()
        _, rms_can = run_session(robot, drv, cfg.rate_hz, cycles)
        summary = drv.summary()
    finally:
        try:
            drv.shutdown()
        finally:  # a failed shutdown must not leave this emulator answering the next test's SDOs
            proc.terminate()
            proc.wait(timeout=30)
    assert summary["missed_tpdos"] == 0 and summary["events"] == [], summary
    assert rms_can.max() <= 1.5 * rms_sim.max(), (np.degrees(rms_sim), np.degrees(rms_can))


def test_bring_up_cyclic_fault_and_stop_over_vcan(emulate: subprocess.Popen[str], robot: RobotModel) -> None:
    import can

    cfg = load_deploy(CONFIG).replace_bus(channel=CHANNEL)
    # TCG is slow: generous bring-up timeouts and heartbeat supervision (2 s / 3 s) on both sides
    cfg = replace(cfg, timeouts=replace(cfg.timeouts, sdo=1.0, boot=10.0, nmt_start=5.0, enable_step=2.0),
                  master=replace(cfg.master, drive_consumer_ms=2000),
                  drives=tuple(replace(d, heartbeat_timeout_ms=3000) for d in cfg.drives))
    sniffer = can.Bus(interface="socketcan", channel=CHANNEL)
    reader = can.BufferedReader()
    notifier = can.Notifier(sniffer, [reader], timeout=0.05)
    drv = CanMotorInterface(cfg, clock="lockstep", deadline_s=2.0)
    try:
        drv.configure()
        drv.activate()
        assert set(drv.drive_states().values()) == {"SWITCHED ON"}
        faulted = False
        for _ in range(2 * FAULT_AT_SYNC):  # the emulator faults node 4 FAULT_AT_SYNC SYNCs after the first one
            state = drv.read()
            drv.write(JointCommand(robot.gravity(state.q)))
            faulted = bool(state.status[3] & JointStatus.DRIVE_FAULT)
            if faulted:
                break
        assert faulted, drv.summary()
        assert any("0x2310" in e.text for e in drv.events), drv.summary()
        for _ in range(200):
            state = drv.read()
            drv.write(JointCommand.torque_off(5))
            if (state.status & JointStatus.BRAKE_ENGAGED).all():
                break
        assert (state.status & JointStatus.BRAKE_ENGAGED).all()
        assert drv.power.states[3] is State.FAULT
        assert np.isfinite(state.q).all()
    finally:
        drv.shutdown()
    time.sleep(0.2)
    notifier.stop()
    sniffer.shutdown()
    frames = []
    while (m := reader.get_message(0.0)) is not None:
        frames.append(m)
    by_id: dict[int, list[bytes]] = {}
    for m in frames:
        by_id.setdefault(m.arbitration_id, []).append(bytes(m.data))
    # the same bytes as on the virtual bus: quick stop on RPDO1, EMCY 0x2310, 8-byte TPDOs
    assert by_id[0x201][-1] == bytes([0x02, 0x00, 0x00, 0x00])
    assert bytes([0x10, 0x23, 0x03, 0, 0, 0, 0, 0]) in by_id[0x084]
    assert all(len(d) == 8 for d in by_id[0x181])
    assert struct.unpack("<H", by_id[0x184][-1][:2])[0] & 0x4F == 0x08  # FAULT


def test_exort_run_against_exort_emulate_with_a_drive_fault(robot: RobotModel, tmp_path: Path) -> None:
    """The issue's check: ``exort emulate`` with an over-current fault on node 4 and ``exort run --backend
    can_motor`` as two processes on vcan0; the reaction is read from the summary JSON, the record and the bus
    capture (``can_rig.check_drive_fault_session``, as test_can_run.py does on the virtual bus)."""
    tmp_path.chmod(0o700)
    config = session_config(tmp_path, interface="socketcan", channel=CHANNEL, rate_hz=RUN_RATE_HZ, tpdo_deadline=0.6)
    emulator = start_emulate(config, "--quiet", "--plant-rate", f"{PLANT_RATE_HZ:g}",
                             "--fault", f"4:overcurrent@{FAULT_AT_S:g}")
    run = subprocess.Popen(
        [sys.executable, "-m", "exort", *run_arguments(config, tmp_path, low_rate_profile(tmp_path, robot,
                                                                                          RUN_RATE_HZ))],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
    )
    failure: AssertionError | None = None
    try:
        try:
            reply = operate(tmp_path, rate_hz=RUN_RATE_HZ, timeout_s=180.0)
        except AssertionError as exc:
            failure = exc
        run.send_signal(signal.SIGTERM)  # operator stop: the run ends once stopped
        output, _ = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
        emulator.terminate()
        emulator.wait(timeout=30)
    assert failure is None, f"{failure}; exort run said:\n{output}\n{session_diagnosis(tmp_path)}"
    check_drive_fault_session(tmp_path, reply)
    assert run.returncode == 0, output


def test_bring_up_on_the_kernels_sync_over_vcan(robot: RobotModel) -> None:
    """``bus.sync: kernel`` on real SocketCAN: the SYNC comes from a BCM task (the master sends none itself);
    bring-up, the enable sequence, cyclic cycles and shutdown run on it. No timing assertions (TCG).

    The emulated plant runs at 500 Hz (the least ``exort emulate`` takes for this config): at 2 Hz every SYNC
    advances it 0.5 s, which at the default 5 kHz is 2500 sub-steps, 37-59 ms on the host and over a period
    under TCG; the BCM's SYNCs, sent on its own timer, then queue in the emulator ahead of the SDO requests
    (diagnosed in the VM: no SDO answer within 5 s at 5 kHz, shutdown in 1.6 s at 500 Hz)."""
    import can

    proc = start_emulate(CONFIG, "--plant-rate", "500")
    cfg = load_deploy(CONFIG).replace_bus(channel=CHANNEL, sync="kernel")
    # 2 Hz: the master's loop under TCG keeps up with the BCM's SYNC
    cfg = replace(cfg, rate_hz=2.0, timeouts=replace(cfg.timeouts, sdo=5.0, boot=10.0, nmt_start=5.0,
                                                     enable_step=4.0),
                  master=replace(cfg.master, drive_consumer_ms=5000),
                  drives=tuple(replace(d, heartbeat_timeout_ms=5000) for d in cfg.drives))
    drv = CanMotorInterface(cfg, clock="lockstep", deadline_s=0.4)
    sent: list[int] = []
    try:
        drv.configure()
        assert drv.bus is not None and drv.cyclic.sync_task is not None
        send = drv.bus.send

        def recording(msg: can.Message, timeout: float | None = None) -> None:
            sent.append(msg.arbitration_id)
            send(msg, timeout)

        drv.bus.send = recording  # type: ignore[method-assign]
        drv.activate()
        for _ in range(20):
            state = drv.read()
            drv.write(JointCommand(robot.gravity(state.q)))
        summary = drv.summary()
    finally:
        try:
            drv.shutdown()
        finally:
            proc.terminate()
            proc.wait(timeout=30)
    assert 0x080 not in sent and sent, sent[:10]
    assert set(summary["drive_states"].values()) == {"OPERATION ENABLED"}, summary  # type: ignore[union-attr]
