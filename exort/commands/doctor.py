"""``exort doctor``: is this machine ready to run the control loop in real time on CAN?

Checks, each with what to fix (see docs/deploy.md):

- kernel preemption model (PREEMPT_RT wanted: ``/sys/kernel/realtime``, ``uname -v``);
- permission for SCHED_FIFO (RLIMIT_RTPRIO or CAP_SYS_NICE: tried for real, then undone);
- the memlock limit (``mlockall`` needs RLIMIT_MEMLOCK unlimited, or large);
- the CAN interface: present, a CAN device, up, its controller state and bitrate (``ip -details -json``);
- the clock source (``tsc`` wanted);
- isolated CPUs (``isolcpus``/``nohz_full``), for the loop's affinity.

Exit status 0 when nothing fails (warnings allowed), 1 otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import resource
import subprocess
from dataclasses import asdict, dataclass
from pathlib import Path

OK, WARN, FAIL = "ok", "warn", "FAIL"
CAN_ARPHRD = "280"  # /sys/class/net/<if>/type of a CAN device


@dataclass(frozen=True)
class Check:
    name: str
    status: str
    detail: str
    fix: str = ""


def _read(root: Path, path: str) -> str | None:
    try:
        return (root / path.lstrip("/")).read_text().strip()
    except OSError:
        return None


def check_kernel(root: Path = Path("/"), version: str | None = None) -> Check:
    version = platform.version() if version is None else version
    fix = "boot a PREEMPT_RT kernel (Debian: apt-get install linux-image-rt-amd64, then reboot into it)"
    if _read(root, "/sys/kernel/realtime") == "1" or "PREEMPT_RT" in version:
        return Check("kernel", OK, f"PREEMPT_RT ({version})")
    mode = _read(root, "/sys/kernel/debug/sched/preempt")
    if "PREEMPT_DYNAMIC" in version or mode:
        chosen = next((w.strip("()") for w in (mode or "").split() if w.startswith("(")), "unknown")
        return Check("kernel", WARN, f"PREEMPT_DYNAMIC, preemption {chosen}: latencies of milliseconds are possible",
                     fix + "; at least boot with preempt=full")
    return Check("kernel", FAIL, f"no full preemption ({version})", fix)


def check_sched_fifo() -> Check:
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    fix = ("allow real-time priority: /etc/security/limits.d/99-exort.conf with '@exort - rtprio 95' (log in "
           "again), or run the systemd unit with LimitRTPRIO=95")
    if not hasattr(os, "sched_setscheduler"):
        return Check("sched_fifo", FAIL, "this platform has no sched_setscheduler", fix)
    before = os.sched_getscheduler(0)
    param = os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except PermissionError:
        return Check("sched_fifo", FAIL, f"SCHED_FIFO refused (RLIMIT_RTPRIO {soft})", fix)
    finally:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, before, param)
    why = f"RLIMIT_RTPRIO {'unlimited' if soft < 0 else soft}" if soft != 0 else "CAP_SYS_NICE"
    return Check("sched_fifo", OK, f"SCHED_FIFO permitted ({why})")


def check_memlock() -> Check:
    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    fix = "raise the memlock limit: '@exort - memlock unlimited' in limits.d, or LimitMEMLOCK=infinity"
    if soft == resource.RLIM_INFINITY:
        return Check("memlock", OK, "unlimited")
    if os.geteuid() == 0:
        return Check("memlock", OK, f"{soft >> 20} MiB, but running as root (CAP_IPC_LOCK): mlockall works")
    if soft >= 1 << 30:
        return Check("memlock", OK, f"{soft >> 20} MiB")
    return Check("memlock", WARN if soft >= 256 << 20 else FAIL,
                 f"{soft >> 20} MiB: mlockall of the Python process (numpy, pinocchio) needs more", fix)


def check_can(channel: str, bitrate: int | None, root: Path = Path("/"), ip_json: str | None = None) -> Check:
    base = f"/sys/class/net/{channel}"
    up = f"ip link set {channel} up type can bitrate {bitrate or 1000000}"
    if _read(root, base + "/type") is None:
        fix = (f"load the driver (modprobe can_raw; for a test bus: ip link add dev {channel} type vcan; "
               f"ip link set up {channel})" if channel.startswith("vcan") else f"connect the adapter, then {up}")
        return Check("can", FAIL, f"no interface {channel}", fix)
    if _read(root, base + "/type") != CAN_ARPHRD:
        return Check("can", FAIL, f"{channel} is not a CAN interface", "pick the CAN channel in the deploy config")
    operstate = _read(root, base + "/operstate") or "unknown"
    if ip_json is None:
        try:
            ip_json = subprocess.run(["ip", "-details", "-json", "link", "show", channel], capture_output=True,
                                     text=True, timeout=5, check=False).stdout
        except (OSError, subprocess.TimeoutExpired):
            ip_json = ""
    info: dict[str, object] = {}
    try:
        info = json.loads(ip_json)[0].get("linkinfo", {}) if ip_json else {}
    except (ValueError, IndexError, AttributeError):
        info = {}
    kind = info.get("info_kind")
    data = info.get("info_data") or {}
    assert isinstance(data, dict)
    if kind == "vcan":
        status = OK if operstate in ("up", "unknown") else FAIL
        return Check("can", status, f"{channel}: virtual CAN, {operstate} (no bitrate, no bus errors)",
                     "" if status == OK else f"ip link set up {channel}")
    state = str(data.get("state", "unknown"))
    rate = (data.get("bittiming") or {}).get("bitrate") if isinstance(data.get("bittiming"), dict) else None
    problems = []
    if operstate not in ("up", "unknown"):
        problems.append(f"interface {operstate}")
    if state not in ("ERROR-ACTIVE", "unknown"):
        problems.append(f"controller {state}")
    if bitrate and rate and int(rate) != bitrate:
        problems.append(f"bitrate {rate}, the config wants {bitrate}")
    detail = f"{channel}: {operstate}, controller {state}, bitrate {rate or 'unknown'}"
    if problems:
        return Check("can", FAIL, detail + " (" + "; ".join(problems) + ")",
                     f"ip link set {channel} down; {up} restart-ms 100")
    return Check("can", OK, detail)


def check_clocksource(root: Path = Path("/")) -> Check:
    current = _read(root, "/sys/devices/system/clocksource/clocksource0/current_clocksource") or "unknown"
    if current == "tsc":
        return Check("clocksource", OK, "tsc")
    available = _read(root, "/sys/devices/system/clocksource/clocksource0/available_clocksource") or ""
    fix = "boot with clocksource=tsc tsc=reliable" if "tsc" in available else "use hardware with an invariant TSC"
    return Check("clocksource", WARN, f"{current} (reading the clock costs more and jitters)", fix)


def check_isolation(root: Path = Path("/")) -> Check:
    isolated = _read(root, "/sys/devices/system/cpu/isolated") or ""
    if isolated:
        return Check("cpu_isolation", OK, f"isolated CPUs {isolated}: pin the loop there (scheduler cpus)")
    return Check("cpu_isolation", WARN, "no isolated CPU",
                 "boot with isolcpus=3 nohz_full=3 rcu_nocbs=3 and set scheduler.cpus: [3]")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=None, help="deploy YAML whose CAN channel and bitrate to check")
    p.add_argument("--channel", default=None, help="CAN interface to check (default: the config's, else can0)")
    p.add_argument("--json", action="store_true", help="print the checks as JSON")


def run(args: argparse.Namespace) -> int:
    channel, bitrate = args.channel, None
    if args.config:
        from exort.assembly.deploy_config import load_deploy

        config = load_deploy(args.config, enforce_bus_load=False)
        if config.bus.interface == "socketcan":
            channel = channel or config.bus.channel
            bitrate = config.bus.bitrate
    elif channel is None:
        channel = "can0"
    checks = [check_kernel(), check_sched_fifo(), check_memlock()]
    if channel is not None:  # a python-can `virtual` config has no interface to check
        checks.append(check_can(channel, bitrate))
    checks += [check_clocksource(), check_isolation()]
    if args.json:
        print(json.dumps([asdict(c) for c in checks], indent=2))
    else:
        for c in checks:
            print(f"[{c.status:>4}] {c.name:<14} {c.detail}")
            if c.fix:
                print(f"{'':>22}fix: {c.fix}")
        failed = sum(c.status == FAIL for c in checks)
        warned = sum(c.status == WARN for c in checks)
        hint = " — see docs/deploy.md" if failed or warned else ""
        print(f"exort doctor: {failed} failed, {warned} warnings{hint}")
    return 1 if any(c.status == FAIL for c in checks) else 0
