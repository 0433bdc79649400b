"""``exort doctor``'s checks on fake sysfs trees, and the command on this machine."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from exort.cli import main
from exort.commands.doctor import FAIL, OK, WARN, check_can, check_clocksource, check_isolation, check_kernel


def tree(root: Path, files: dict[str, str]) -> Path:
    for path, text in files.items():
        f = root / path.lstrip("/")
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text + "\n")
    return root


def test_kernel_preemption_model(tmp_path: Path) -> None:
    assert check_kernel(tree(tmp_path / "rt", {"/sys/kernel/realtime": "1"}), "#1 SMP").status == OK
    assert check_kernel(tmp_path / "none", "#1 SMP PREEMPT_RT Debian").status == OK
    dyn = check_kernel(tree(tmp_path / "dyn", {"/sys/kernel/debug/sched/preempt": "none voluntary (full)"}),
                       "#1 SMP PREEMPT_DYNAMIC")
    assert dyn.status == WARN and "preemption full" in dyn.detail
    plain = check_kernel(tmp_path / "plain", "#1 SMP")
    assert plain.status == FAIL and "linux-image-rt-amd64" in plain.fix


def test_clocksource_and_isolation(tmp_path: Path) -> None:
    cs = "/sys/devices/system/clocksource/clocksource0/"
    assert check_clocksource(tree(tmp_path / "a", {cs + "current_clocksource": "tsc"})).status == OK
    hpet = check_clocksource(tree(tmp_path / "b", {cs + "current_clocksource": "hpet",
                                                    cs + "available_clocksource": "tsc hpet acpi_pm"}))
    assert hpet.status == WARN and "clocksource=tsc" in hpet.fix
    assert check_isolation(tree(tmp_path / "c", {"/sys/devices/system/cpu/isolated": "3"})).status == OK
    assert check_isolation(tmp_path / "d").status == WARN


def ip(kind: str, state: str = "ERROR-ACTIVE", bitrate: int = 1000000) -> str:
    data = {} if kind == "vcan" else {"state": state, "bittiming": {"bitrate": bitrate}}
    return json.dumps([{"ifname": "can0", "linkinfo": {"info_kind": kind, "info_data": data}}])


def test_can_interface(tmp_path: Path) -> None:
    up = tree(tmp_path / "up", {"/sys/class/net/can0/type": "280", "/sys/class/net/can0/operstate": "up"})
    assert check_can("can0", 1000000, up, ip("can")).status == OK
    wrong = check_can("can0", 1000000, up, ip("can", bitrate=500000))
    assert wrong.status == FAIL and "bitrate 500000, the config wants 1000000" in wrong.detail
    assert "ip link set can0 up type can bitrate 1000000" in wrong.fix
    passive = check_can("can0", None, up, ip("can", state="ERROR-PASSIVE"))
    assert passive.status == FAIL and "controller ERROR-PASSIVE" in passive.detail
    missing = check_can("can0", 1000000, tmp_path / "empty", "")
    assert missing.status == FAIL and "no interface can0" in missing.detail
    eth = tree(tmp_path / "eth", {"/sys/class/net/can0/type": "1"})
    assert check_can("can0", None, eth, "").status == FAIL
    vcan = tree(tmp_path / "v", {"/sys/class/net/vcan0/type": "280", "/sys/class/net/vcan0/operstate": "unknown"})
    assert check_can("vcan0", 1000000, vcan, ip("vcan")).status == OK


def test_doctor_command_reports_every_check(capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["doctor", "--json", "--channel", "vcan0"])
    checks = json.loads(capsys.readouterr().out)
    assert [c["name"] for c in checks] == ["kernel", "sched_fifo", "memlock", "can", "clocksource", "cpu_isolation"]
    assert status == (1 if any(c["status"] == FAIL for c in checks) else 0)
    assert all(c["fix"] for c in checks if c["status"] != OK)
