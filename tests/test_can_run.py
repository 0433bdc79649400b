"""``exort run --backend can_motor`` end to end on python-can's ``virtual`` bus, the drives emulated in-process.

The issue's check, hardware-free: an EMCY over-current fault injected into one emulated drive while the
session runs; the reaction is read back from the summary JSON, the record and the bus capture
(``can_rig.check_drive_fault_session``). ``exort run`` on CAN runs in real time, with the emulated drives
in this process: a stall of the machine stalls them too, so their TPDOs come late. ``RATE_HZ`` keeps the
longest stall this shared machine has (350 ms, several times a minute) shorter than the stale-state
monitor's window (3 cycles), so that only the injected fault trips; a longer stall would show as a second
fault and fail the test, not pass it.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path
from typing import Any

from can_rig import (
    SAFETY_BASE,
    check_drive_fault_session,
    low_rate_profile,
    operate,
    run_arguments,
    session_config,
    session_diagnosis,
)

from drivers.can_motor.emulator import build_emulator
from drivers.sim_backend.build import make_plant
from exort.assembly.deploy_config import load_deploy
from exort.cli import main
from exort.config import read_yaml
from exort.model import RobotModel
from exort.trajectory.patient import load_patient

#: the longest stall of this shared machine (50-350 ms, several times a minute)
MAX_STALL_S = 0.35
#: the stale-state monitor's window (monitors.stale_cycles = 3 cycles, can_rig.low_rate_profile keeps it) at
#: this rate is 0.6 s: longer than any stall
RATE_HZ = 5.0


def test_run_on_can_reacts_to_an_emcy_drive_fault_and_resets(robot: RobotModel, tmp_path: Path) -> None:
    stale_cycles = read_yaml(SAFETY_BASE)["monitors"]["stale_cycles"]
    assert stale_cycles / RATE_HZ > MAX_STALL_S, "a stall of the machine could trip stale_state at this rate"
    tmp_path.chmod(0o700)
    config = session_config(tmp_path, interface="virtual", channel=f"run-{os.getpid()}", rate_hz=RATE_HZ)
    emulator = build_emulator(load_deploy(config, joint_names=robot.joint_names), make_plant(robot, rate_hz=1000),
                              clock="sync", q0=load_patient("default", robot).rest)
    operator: dict[str, Any] = {}
    running = threading.Event()

    def operate_then_stop() -> None:
        try:
            operator["reset"] = operate(tmp_path, rate_hz=RATE_HZ, inject=lambda: emulator.inject(4, "overcurrent"),
                                      timeout_s=30.0)
        except BaseException as exc:  # reported by the main thread
            operator["error"] = exc
        finally:
            if running.is_set():
                os.kill(os.getpid(), signal.SIGTERM)  # exort run's handler: operator stop, then exit

    emulator.start()
    thread = threading.Thread(target=operate_then_stop, name="operator")
    # exort run installs its own handler and restores this one: a SIGTERM that comes late is ignored
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: None)
    try:
        running.set()
        thread.start()
        rc = main(run_arguments(config, tmp_path, low_rate_profile(tmp_path, robot, RATE_HZ)))
    finally:
        running.clear()
        thread.join(timeout=40.0)
        emulator.stop()
        signal.signal(signal.SIGTERM, previous)
    if "error" in operator:  # name what tripped instead
        raise AssertionError(f"{operator['error']}\n{session_diagnosis(tmp_path)}")
    assert emulator.error is None, emulator.error
    check_drive_fault_session(tmp_path, operator["reset"])
    assert rc == 0


def test_can_estop_frame_is_an_estop_input_of_the_supervisor(robot: RobotModel, tmp_path: Path) -> None:
    """``exort run``'s assembly wires the config's CAN e-stop frame to ``SafetySupervisor.set_estop_input``:
    the frame read in a cycle latches ESTOP in that cycle; while it is pressed a reset is refused."""
    import can

    from exort.assembly.build import assemble
    from safety.state import Event, RunState

    config = session_config(tmp_path, interface="virtual", channel=f"estop-{os.getpid()}", rate_hz=RATE_HZ)
    config.write_text(config.read_text() + "estop: {cob_id: 0x010, payload: [1]}\n")
    emulator = build_emulator(load_deploy(config, joint_names=robot.joint_names), make_plant(robot, rate_hz=1000),
                              clock="sync", q0=load_patient("default", robot).rest)
    emulator.start()
    button = can.Bus(interface="virtual", channel=f"estop-{os.getpid()}")
    try:
        controller, safety = low_rate_profile(tmp_path, robot, RATE_HZ)
        run = assemble(backend="can_motor", deploy=str(config), controller=str(controller), safety=str(safety))
        try:
            run.loop.joints.activate()
            run.loop.step()
            assert run.supervisor.state is RunState.IDLE
            button.send(can.Message(arbitration_id=0x010, data=b"\x01", is_extended_id=False))
            time.sleep(0.05)
            run.loop.step()
            assert run.supervisor.state is RunState.ESTOP and run.supervisor.estop_input
            refused = run.supervisor.request(Event.RESET, "test")
            run.loop.step()
            assert run.supervisor.state is RunState.ESTOP and refused.result is not None
            assert not refused.result.accepted and "e-stop input is still pressed" in refused.result.reason
            button.send(can.Message(arbitration_id=0x010, data=b"\x00", is_extended_id=False))
            time.sleep(0.05)
            run.loop.step()
            assert not run.supervisor.estop_input
            assert [e["source"] for e in run.supervisor.log.dicts() if e["kind"] == "fault"] == ["CAN e-stop"]
        finally:
            run.loop.joints.shutdown()
    finally:
        button.shutdown()
        emulator.stop()
