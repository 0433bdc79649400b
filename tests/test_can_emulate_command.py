"""``exort emulate`` (in a thread, on a virtual channel) driven by the CAN driver, with a scheduled fault
and a ``--can-log`` capture that python-can's readers read back."""

from __future__ import annotations

import threading
import time
from dataclasses import replace
from pathlib import Path

import can
import pytest
from can_rig import virtual_config

from drivers.can_motor.master import CanMotorInterface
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
    cfg = virtual_config()
    log = tmp_path / f"bus{suffix}"
    # the fault comes 2 s after the first SYNC: after the enable sequence even on a loaded machine (a fault
    # during the sequence fails activation, test_can_driver.py; with both cores busy it took over 1 s)
    at = 2.0
    # the plant at the SYNC rate: a wall-clock emulator whose 5 kHz plant falls behind answers the enable
    # sequence late, and the fault then lands inside it on a slow machine; this test is about the fault and the
    # capture, not the plant's fidelity
    args = ["emulate", str(DEPLOY), "--channel", cfg.bus.channel, "--duration", f"{at + 4.0:g}",
            "--fault", f"3:overcurrent@{at:g}", "--can-log", str(log), "--plant-rate", f"{cfg.rate_hz:g}"]
    result: list[int] = []
    thread = threading.Thread(target=lambda: result.append(main(args)))
    thread.start()
    time.sleep(0.5)  # the emulator has booted its drives
    # heartbeat and bring-up timing have their own tests (test_can_driver.py); here, on a loaded machine, a
    # stall of the emulator's thread (up to 350 ms) must neither quick-stop the drives nor time a bring-up step
    # out (an SDO answer, a CiA-402 transition: 0.3 and 0.25 s by default), as in test_can_socketcan.py
    drv = CanMotorInterface(replace(cfg, master=replace(cfg.master, drive_consumer_ms=2000),
                                    drives=tuple(replace(d, heartbeat_timeout_ms=2000) for d in cfg.drives),
                                    timeouts=replace(cfg.timeouts, sdo=1.0, enable_step=2.0)),
                            deadline_s=0.05)  # the emulator shares this process's GIL: as can_rig.rig does
    faulted_at = None
    try:
        drv.configure()
        drv.activate()
        t0 = time.monotonic()
        while faulted_at is None and thread.is_alive():
            state = drv.read()
            drv.write(JointCommand(robot.gravity(state.q)))
            if state.status[2] & JointStatus.DRIVE_FAULT:
                faulted_at = time.monotonic() - t0
            time.sleep(cfg.period_s)
    finally:
        drv.shutdown()
    thread.join()
    assert result == [0]
    assert faulted_at is not None  # the master saw node 3's fault in its statusword
    out = capsys.readouterr().out
    assert "injected overcurrent into node 3" in out and "node 3: transition 13: fault 0x2310" in out
    frames = list(can.LogReader(str(log)))
    ids = {m.arbitration_id for m in frames}
    assert {0x000, 0x080, 0x603, 0x583, 0x183, 0x203, 0x703, 0x083, 0x77F} <= ids  # both directions
    emcy = [m for m in frames if m.arbitration_id == 0x083]
    assert bytes([0x10, 0x23, 0x03, 0, 0, 0, 0, 0]) in [bytes(m.data) for m in emcy]
    # "@2" counts from the first SYNC on the bus (the master's enable sequence already SYNCs), never
    # earlier; it lands within the emulator's 50 ms poll of its fault schedule, plus a stall of this shared
    # machine (up to 350 ms), later
    first_sync = next(m.timestamp for m in frames if m.arbitration_id == 0x080)
    assert at <= emcy[0].timestamp - first_sync < at + 0.05 + 0.35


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
