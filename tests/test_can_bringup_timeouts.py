"""CanMotorInterface against emulated drives (python-can virtual bus): bring-up that waits as long as a drive
needs. A drive's own enable-step and NMT-start timeouts are honoured and named when they run out, a missing
drive and a drive that never settles time out naming node and step, and bad timeouts are refused at load."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import can
import pytest
from can_rig import config_with, rig, virtual_config

from drivers.can_motor import objects as ob
from drivers.can_motor.cia402 import State
from drivers.can_motor.emulator import EmulatedDrive
from drivers.can_motor.master import CanMotorInterface
from drivers.can_motor.objects import NmtCommand, NmtState
from drivers.can_motor.sdo_plan import drive_plan
from exort.assembly.deploy_config import load_deploy
from exort.model import RobotModel
from hal.errors import CommTimeoutError, ConfigError


def test_a_drive_with_its_own_enable_step_timeout_may_take_that_long(robot: RobotModel, tmp_path: Path) -> None:
    """Node 2 (``timeouts: {enable_step: 1.5}`` in its own entry) takes 1 s of simulated time to act on its
    first controlword (a brake release, a DC-bus precharge): activation waits for it; with the deploy-wide
    0.25 s the same drive fails the step, named."""
    text = {"node_id: 2,": "node_id: 2, timeouts: {enable_step: 1.5},"}
    own = load_deploy(config_with(tmp_path, **text)).replace_bus(channel="own-timeouts")
    assert own.timeouts_of(own.drives[1]).enable_step == 1.5 and own.timeouts_of(own.drives[0]).enable_step == 0.25
    for cfg, waits in ((own, True), (virtual_config(), False)):
        with rig(robot, cfg, activate=False) as r:
            drive = r.emu.by_id[2]
            on_controlword = drive.on_controlword
            ready_at = r.time.now() + 1.0

            def slow_to_act(controlword: int, act: Callable[[int], None] = on_controlword,
                            ready_at: float = ready_at) -> None:
                if r.time.now() >= ready_at:
                    act(controlword)

            drive.on_controlword = slow_to_act  # type: ignore[method-assign]
            if waits:
                r.drv.activate()
                assert r.time.now() >= ready_at
                assert all(d.state is State.SWITCHED_ON for d in r.emu.drives)
            else:
                with pytest.raises(CommTimeoutError, match=r"node 2 \(shoulder_abduction\): bring-up step 4 "
                                                           r"\(enable\), transition 2 \(shutdown\): .* after 0.25 s"):
                    r.drv.activate()
                drive.on_controlword = on_controlword  # type: ignore[method-assign]


def test_missing_drive_is_a_timeout_naming_node_and_step(robot: RobotModel) -> None:
    cfg = virtual_config()
    drv = CanMotorInterface(replace(cfg, timeouts=replace(cfg.timeouts, boot=0.1)))
    with pytest.raises(CommTimeoutError, match=r"node 1 \(shoulder_flexion\): bring-up step 1 \(NMT reset "
                                               r"communication\): no drive answered on the virtual bus '[^']+' "
                                               r"within 0.1 s"):
        drv.configure()
    drv.shutdown()


def test_a_drive_that_keeps_falling_back_times_the_enable_step_out(robot: RobotModel) -> None:
    """Node 3 drops back to SWITCH ON DISABLED whenever it is switched on (as a drive whose DC link collapses
    when its power stage comes on): the statusword changes every cycle, READY TO SWITCH ON, SWITCH ON
    DISABLED, ..., without getting anywhere. The step's timer restarts only in a state not seen before in this
    activation, so activation times out naming the node (a timer restarted at every change would never let
    activate() return). The guard stops a hung activation after many times the SYNCs it can take."""
    cfg = virtual_config()
    cfg = replace(cfg, timeouts=replace(cfg.timeouts, enable_step=0.1))
    step_cycles = round(cfg.timeouts.enable_step / cfg.period_s)
    guard = 10 * (len(State) + 1) * step_cycles
    with rig(robot, cfg, activate=False) as r:
        drive = r.emu.drives[2]
        enter = drive._enter

        def falls_back(t: object) -> None:
            enter(t)  # type: ignore[arg-type]
            if drive.state is State.SWITCHED_ON:
                drive.state = State.SWITCH_ON_DISABLED

        drive._enter = falls_back  # type: ignore[method-assign]
        bus = r.drv.bus
        assert bus is not None
        send, syncs = bus.send, [0]

        def counting_send(msg: can.Message, timeout: float | None = None) -> None:
            send(msg, timeout)
            if msg.arbitration_id == 0x080:
                syncs[0] += 1
                assert syncs[0] < guard, "activate() did not time out"

        bus.send = counting_send  # type: ignore[method-assign]
        with pytest.raises(CommTimeoutError, match=r"node 3 \(shoulder_rotation\): bring-up step 4 \(enable\)"):
            r.drv.activate()
        assert sum(e == "transition 2: READY TO SWITCH ON" for e in drive.events) > 2  # it did keep changing


def operational_late(drive: EmulatedDrive, now: Callable[[], float], delay: float) -> list[float]:
    """``drive``'s heartbeat says PRE-OPERATIONAL for ``delay`` s after NMT start (the list gets the start's
    time), as a drive that runs its own start-up first."""
    on_nmt = drive.on_nmt
    started: list[float] = []

    def slow_to_start(command: int, t: float) -> list[tuple[int, bytes]]:
        if command == NmtCommand.START:
            started.append(now())
        return on_nmt(command, t)

    def heartbeat() -> tuple[int, bytes]:
        late = drive.nmt is NmtState.OPERATIONAL and now() < started[0] + delay
        return ob.heartbeat_cob(drive.id), bytes((int(NmtState.PRE_OPERATIONAL if late else drive.nmt),))

    drive.on_nmt = slow_to_start  # type: ignore[method-assign]
    drive.heartbeat = heartbeat  # type: ignore[method-assign]
    return started


def test_a_drive_with_its_own_nmt_start_timeout_may_take_that_long(robot: RobotModel, tmp_path: Path) -> None:
    """Node 4 (``timeouts: {nmt_start: 3}`` in its own entry) says OPERATIONAL in its heartbeat only 2 s of
    simulated time after NMT start: step 3 waits for it, the plan says 3 s for node 4 alone; with the
    deploy-wide 1 s the same drive fails step 3, named."""
    own = load_deploy(config_with(tmp_path, **{"node_id: 4,": "node_id: 4, timeouts: {nmt_start: 3},"})
                      ).replace_bus(channel="own-nmt-start")
    assert [own.timeouts_of(d).nmt_start for d in own.drives] == [1.0, 1.0, 1.0, 3.0, 1.0]
    assert "  NMT start; OPERATIONAL heartbeat within 3 s" in drive_plan(own, own.drives[3])
    assert "  NMT start; OPERATIONAL heartbeat within 1 s" in drive_plan(own, own.drives[2])
    for cfg, waits in ((own, True), (virtual_config(), False)):
        with rig(robot, cfg, configure=False) as r:
            started = operational_late(r.emu.by_id[4], r.time.now, 2.0)
            if waits:
                r.drv.configure()
                assert r.time.now() >= started[0] + 2.0
            else:
                with pytest.raises(CommTimeoutError, match=r"node 4 \(elbow_flexion\): bring-up step 3 \(NMT start\)"
                                                           r": no OPERATIONAL heartbeat within 1 s"):
                    r.drv.configure()
                assert r.time.now() < started[0] + 2.0


@pytest.mark.parametrize(("edit", "key", "message"), [
    ({"node_id: 2,": "node_id: 2, timeouts: {nmt_start: 0.01},"}, r"drives\[1\]\.timeouts\.nmt_start",
     r"0.01 s does not exceed node 2 \(shoulder_abduction\)'s heartbeat_ms 20"),
    ({"nmt_start: 1.0": "nmt_start: 0.015"}, r"timeouts\.nmt_start",
     r"0.015 s does not exceed node 1 \(shoulder_flexion\)'s heartbeat_ms 20"),
    ({"node_id: 3,": "node_id: 3, timeouts: {nmt_start: 100},"}, r"drives\[2\]\.timeouts\.nmt_start",
     r"100 is not a time in \[0.01, 60.0\] s \(node 3 \(shoulder_rotation\)\)"),
    ({"node_id: 3,": "node_id: 3, timeouts: {nmt_strat: 2},"}, r"drives\[2\]\.timeouts\.nmt_strat",
     r"unknown key \(node 3 \(shoulder_rotation\): a drive's own timeouts are boot, sdo, nmt_start, enable_step\)"),
])
def test_a_drives_own_timeouts_are_refused_naming_the_node(tmp_path: Path, edit: dict[str, str], key: str,
                                                           message: str) -> None:
    with pytest.raises(ConfigError, match=rf"deploy.yaml: {key}: {message}"):
        load_deploy(config_with(tmp_path, **edit))
