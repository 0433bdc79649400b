"""``exort emulate`` (in a thread, on a virtual channel) driven by the CAN driver, with a scheduled fault
and a ``--can-log`` capture that python-can's readers read back."""

from __future__ import annotations

import signal
import threading
import time
from dataclasses import replace
from pathlib import Path

import can
import pytest
from can_rig import virtual_config

from drivers.can_motor import objects as ob
from drivers.can_motor.master import CanMotorInterface
from drivers.can_motor.objects import NmtState
from exort.cli import main
from exort.commands.emulate import parse_fault
from exort.model import RobotModel
from exort.paths import CONFIG_DIR
from hal.errors import ConfigError
from hal.types import JointCommand, JointStatus

DEPLOY = CONFIG_DIR / "deploy" / "exo5_virtual.yaml"


@pytest.mark.parametrize("suffix", [".asc", ".log"])
def test_emulate_with_a_fault_and_a_capture(robot: RobotModel, tmp_path: Path, suffix: str,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    """``exort emulate --clock sync`` on this thread, the driver on another, stopped by Ctrl-C (SIGINT) once the
    driver has seen the fault: the fault's time counts SYNCs (one period each), so it lands after the same
    number of SYNCs on any machine, and the session lasts as long as the driver needs, not a fixed time."""
    cfg = virtual_config()
    log = tmp_path / f"bus{suffix}"
    at = 0.2  # after the first SYNC, in SYNC periods: past the enable sequence (a handful of SYNCs)
    args = ["emulate", str(DEPLOY), "--channel", cfg.bus.channel, "--clock", "sync",
            "--fault", f"3:overcurrent@{at:g}", "--can-log", str(log), "--plant-rate", f"{cfg.rate_hz:g}"]
    driven: dict[str, object] = {}
    listener = can.Bus(interface="virtual", channel=cfg.bus.channel)  # open before exort emulate starts

    def wait_for_boot_ups(timeout: float) -> None:
        """Until exort emulate's drives have sent their boot-up messages (it is up)."""
        pending = {ob.heartbeat_cob(d.node_id) for d in cfg.drives}
        while pending and (m := listener.recv(timeout)) is not None:
            if bytes(m.data) == bytes([NmtState.BOOT_UP]):
                pending.discard(m.arbitration_id)
        listener.shutdown()

    def drive() -> None:
        # the emulator shares this process's GIL and runs on the host's clock: timeouts that only a hung process
        # reaches, so that only the injected fault shows
        slack = 10.0
        drv = CanMotorInterface(replace(cfg, master=replace(cfg.master, drive_consumer_ms=round(slack * 1000)),
                                        drives=tuple(replace(d, heartbeat_timeout_ms=round(slack * 1000))
                                                     for d in cfg.drives),
                                        timeouts=replace(cfg.timeouts, sdo=slack, enable_step=slack, boot=slack)),
                                deadline_s=slack * cfg.period_s)
        try:
            wait_for_boot_ups(slack)
            drv.configure()
            drv.activate()
            while "faulted" not in driven:
                state = drv.read()
                drv.write(JointCommand(robot.gravity(state.q)))
                if state.status[2] & JointStatus.DRIVE_FAULT:
                    driven["faulted"] = True
                time.sleep(cfg.period_s)
        except BaseException as exc:  # reported by this test's thread
            driven["error"] = exc
        finally:
            drv.shutdown()
            signal.pthread_kill(threading.main_thread().ident or 0, signal.SIGINT)  # Ctrl-C to exort emulate

    driver = threading.Thread(target=drive, name="driver")
    driver.start()
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        result = main(args)
    finally:
        signal.signal(signal.SIGINT, previous)
        driver.join()
    assert "error" not in driven, driven
    assert result == 0 and driven.get("faulted")  # the master saw node 3's fault in its statusword
    out = capsys.readouterr().out
    assert "injected overcurrent into node 3" in out and "node 3: transition 13: fault 0x2310" in out
    frames = list(can.LogReader(str(log)))
    ids = {m.arbitration_id for m in frames}
    assert {0x000, 0x080, 0x603, 0x583, 0x183, 0x203, 0x703, 0x083, 0x77F} <= ids  # both directions
    emcy_at = next(k for k, m in enumerate(frames) if m.arbitration_id == 0x083 and m.data[0] == 0x10)
    assert bytes(frames[emcy_at].data) == bytes([0x10, 0x23, 0x03, 0, 0, 0, 0, 0])
    # "@0.2" counts SYNC periods from the first SYNC on the bus (the master's enable sequence already SYNCs):
    # never earlier than 0.2 s / period SYNCs after it
    syncs_before = sum(m.arbitration_id == 0x080 for m in frames[:emcy_at])
    assert syncs_before - 1 >= round(at / cfg.period_s)


def test_fault_option_parsing() -> None:
    f = parse_fault("2:delay_tpdo=0.004@1.5")
    assert (f.node, f.kind, f.parameter, f.at_s) == (2, "delay_tpdo", 0.004, 1.5)
    with pytest.raises(ConfigError, match="unknown fault 'meltdown'"):
        parse_fault("2:meltdown@1")
    with pytest.raises(ConfigError, match="expected NODE:KIND"):
        parse_fault("overcurrent")
    with pytest.raises(ConfigError, match=r"'4:silent@-1': SECONDS -1 must be >= 0"):
        parse_fault("4:silent@-1")
    for malformed in ("4:silent@1.2.3", "4:delay_tpdo=0.0.1@1"):  # refused as a format error, not a traceback
        with pytest.raises(ConfigError, match="expected NODE:KIND"):
            parse_fault(malformed)
