"""Test rig for the CAN driver: emulated drives and the driver on a private python-can ``virtual`` channel."""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import can
import numpy as np

from drivers.can_motor.config import DeployConfig
from drivers.can_motor.emulator import DriveEmulator, EmulatorClock, build_emulator
from drivers.can_motor.master import CanMotorInterface
from drivers.can_motor.timebase import SimulatedTime
from drivers.sim_backend.build import make_plant
from exort.assembly.deploy_config import load_deploy
from exort.model import RobotModel
from exort.paths import CONFIG_DIR
from hal.types import JointCommand, JointState

Q0 = np.array([0.3, 0.3, 0.0, 1.0, 0.0])
_channels = itertools.count()


def virtual_config(name: str = "exo5_virtual", **drive_changes: object) -> DeployConfig:
    """The shipped virtual config on a fresh channel; ``drive_changes`` replace fields of every drive."""
    cfg = load_deploy(name).replace_bus(interface="virtual", channel=f"test-{next(_channels)}")
    if drive_changes:
        cfg = replace(cfg, drives=tuple(replace(d, **drive_changes) for d in cfg.drives))  # type: ignore[arg-type]
    return cfg


class Sniffer:
    """Every frame on the channel, in order (a third bus instance). python-can's ``virtual`` bus queues a frame
    for every other instance inside ``send``, so in lockstep every frame sent so far is already there."""

    def __init__(self, cfg: DeployConfig) -> None:
        self.bus = can.Bus(interface="virtual", channel=cfg.bus.channel)
        self.frames: list[can.Message] = []

    def collect(self) -> list[can.Message]:
        while (m := self.bus.recv(0.0)) is not None:
            self.frames.append(m)
        return self.frames

    def with_id(self, cob_id: int) -> list[bytes]:
        return [bytes(m.data) for m in self.collect() if m.arbitration_id == cob_id]

    def stop(self) -> None:
        self.bus.shutdown()


@dataclass
class Rig:
    cfg: DeployConfig
    emu: DriveEmulator
    drv: CanMotorInterface
    robot: RobotModel
    time: SimulatedTime

    def cycle(self, command: JointCommand | None = None) -> JointState:
        """One cycle: read, then write ``command`` (default: gravity compensation)."""
        state = self.drv.read()
        if command is None:
            command = JointCommand(self.robot.gravity(state.q))
        self.drv.write(command)
        return state

    def run(self, cycles: int, command: JointCommand | None = None) -> JointState:
        """``cycles`` cycles, each one period of simulated time after the last."""
        state = self.drv.state
        for _ in range(cycles):
            state = self.cycle(command)
        return state


@contextmanager
def rig(robot: RobotModel, cfg: DeployConfig | None = None, *, emulator_clock: EmulatorClock = "sync",
        deadline_s: float | None = None, activate: bool = True, configure: bool = True,
        q0: np.ndarray = Q0, can_log: Path | None = None) -> Iterator[Rig]:
    """The driver and emulated drives in lockstep on one ``SimulatedTime``: the drives answer inside the
    master's send, and every timeout, deadline and heartbeat on either side runs on that time, so the
    frames and their timing are the same on any machine. ``emulator_clock``: the plant advances one period
    per SYNC (``sync``) or follows the simulated time (``wall``)."""
    cfg = cfg or virtual_config()
    clock = SimulatedTime()
    emu = build_emulator(cfg, make_plant(robot), clock=emulator_clock, q0=q0, timebase=clock)
    emu.start(thread=False)
    bus = emu.master_bus()
    drv = CanMotorInterface(cfg, clock="lockstep", deadline_s=deadline_s, bus=bus, timebase=clock, can_log=can_log)
    try:
        if configure:
            drv.configure()
            if activate:
                drv.activate()
        yield Rig(cfg, emu, drv, robot, clock)
    finally:
        drv.shutdown()
        bus.shutdown()
        emu.stop()
    assert emu.error is None, f"the emulator's thread failed: {emu.error!r}"




# ---- `exort run --backend can_motor` against emulated drives (test_can_run.py, test_can_socketcan.py) ----------
#: the in-process virtual-bus deploy config of the driver tests
VIRTUAL = CONFIG_DIR / "deploy" / "exo5_virtual.yaml"
SESSION_BASE = CONFIG_DIR / "deploy" / "exo5_vcan_500hz.yaml"
SAFETY_BASE = SESSION_BASE.parent.parent / "safety" / "default.yaml"
#: SYNC periods each enable transition may take: one to act on it, the rest for TPDOs that come late
#: (on a loaded machine a SYNC's TPDOs can take two periods while another process is busy)
ENABLE_STEP_CYCLES = 20


def session_config(directory: Path, *, interface: str, channel: str, rate_hz: float,
                   tpdo_deadline: float = 0.8) -> Path:
    """The 500 Hz SocketCAN deploy config rewritten for an ``exort run`` session test, as a file.

    On ``interface``/``channel`` at ``rate_hz``: ``exort run`` on CAN runs in real time, and a low rate
    leaves room for a loaded machine or the VM's TCG emulation (a CAN round trip of ~0.5 ms, Python ~40×
    slower). Heartbeat supervision of 2 s in both directions (drive heartbeats every 200 ms), slow bring-up
    timeouts (each enable transition ``ENABLE_STEP_CYCLES`` periods, at least 2 s) and a TPDO deadline of
    ``tpdo_deadline`` periods, so that only the injected fault can trip.
    The master's heartbeat also every 200 ms (while active it goes out from ``read()``, at most once a cycle):
    the shipped 20 ms would be 50 frames a second that every process on the bus handles, which under TCG
    is CPU the drives' SYNC responses need.
    """
    text = SESSION_BASE.read_text()
    edits = {
        "interface: socketcan": f"interface: {interface}", "channel: vcan0": f"channel: {channel}",
        "rate_hz: 500": f"rate_hz: {rate_hz:g}",
        "heartbeat_ms: 20\n  drive_consumer_ms: 100": "heartbeat_ms: 200\n  drive_consumer_ms: 2000",
        "heartbeat_ms: 20\n  heartbeat_timeout_ms: 60": "heartbeat_ms: 200\n  heartbeat_timeout_ms: 2000",
        "boot: 2.0": "boot: 10.0", "sdo: 0.3": "sdo: 1.0", "nmt_start: 1.0": "nmt_start: 5.0",
        "enable_step: 0.25": f"enable_step: {max(2.0, ENABLE_STEP_CYCLES / rate_hz):g}",
        "tpdo_deadline: 0.6": f"tpdo_deadline: {tpdo_deadline:g}",
    }
    for old, new in edits.items():
        assert old in text, old
        text = text.replace(old, new)
    path = directory / f"session_{interface}.yaml"
    path.write_text(text)
    return path


def low_rate_profile(directory: Path, robot: RobotModel, rate_hz: float) -> tuple[Path, Path]:
    """A controller and a safety config for a session at a low control rate, as files: (controller, safety).

    The shipped gains and the 8 Hz hold of the stop law are for ≥ 400 Hz; sampled at ``rate_hz`` with a
    cycle of delay they go unstable (k_d·T/M > 2 on the forearm below ~400 Hz). Here: PD + gravity
    compensation, critically damped at ω = 2π·rate/25 on the reflected inertia at rest (k_d·T/M = 0.5),
    the hold at the same bandwidth, a tracking-error bound of 1 rad (the soft loop lags the reference by
    Coulomb friction / k_p), ARMING for 1 s of cycles and a stall of 1 s of periods (the most the safety config
    allows). Everything else is the shipped safety config.
    """
    from exort.trajectory.patient import load_patient

    omega = 2.0 * np.pi * rate_hz / 25.0
    m = np.diag(robot.mass_matrix(load_patient("default", robot).rest))
    controller = directory / "pd_low_rate.yaml"
    controller.write_text(
        f"type: pd_gravity\ndescription: PD + gravity compensation for {rate_hz:g} Hz\nparams:\n"
        f"  kp: {[round(float(x), 4) for x in m * omega**2]}\n  kd: {[round(float(x), 4) for x in 2 * m * omega]}\n")
    text = SAFETY_BASE.read_text()
    for old, new in {"tracking_error: 0.2 ": "tracking_error: 1.0 ",
                     "hold_bandwidth_hz: 8.0": f"hold_bandwidth_hz: {omega / (2 * np.pi):.3f}",
                     "arming_cycles: 20 ": f"arming_cycles: {max(3, round(rate_hz))} ",
                     "stall_periods: 100 ": f"stall_periods: {max(2, math.floor(rate_hz))} "}.items():
        assert old in text, old
        text = text.replace(old, new)
    safety = directory / "safety_low_rate.yaml"
    safety.write_text(text)
    return controller, safety


def run_arguments(config: Path, directory: Path, profile: tuple[Path, Path]) -> list[str]:
    """``exort run`` arguments for a CAN session test: record, summary JSON, control socket and bus capture in
    ``directory``; ``profile`` from ``low_rate_profile``."""
    sock = directory / "ctl"
    sock.mkdir(mode=0o700, exist_ok=True)
    return ["run", "--backend", "can_motor", "--deploy", str(config), "--controller", str(profile[0]),
            "--safety", str(profile[1]), "--quiet",
            "--rerun", "off", "--hold", "0.2", "--out", str(directory / "record"), "--json", str(directory / "s.json"),
            "--socket", str(sock / "ctl.sock"), "--can-log", str(directory / "bus.log")]


#: the operator's reset attempts, and the refusals after which an operator tries again: causes of the reset
#: cycle itself (a late cycle, late TPDOs), never the fault
RESET_ATTEMPTS = 3
TRANSIENT_REFUSALS = ("cause persists: overrun_streak", "cause persists: stale_state")


def operate(directory: Path, *, rate_hz: float, inject: Callable[[], None] | None = None,
            timeout_s: float = 60.0) -> dict[str, Any]:
    """The operator's side of a fault session, through ``exort ctl``'s socket, looking once per control
    period (1/``rate_hz``): with ``inject``, wait for RUNNING and call it; wait for the latched FAULT, then
    reset as an operator would, once the stop is over and the state is fresh again: nothing but the drive
    fault itself has persisted for as many control cycles in a row (counted by the supervisor's cycle
    number) as the stale-state monitor needs to call a state stale (``monitors.stale_cycles`` of the
    shipped safety config, which ``low_rate_profile`` keeps). A reset while the drives still quick-stop,
    or in a cycle whose TPDOs came late (under the VM's TCG), is refused for that cause, rightly; after such a
    refusal (a late cycle or a stale state only) the operator waits for a fresh state again and retries, at
    most ``RESET_ATTEMPTS`` times. Returns the last reset's reply."""
    from exort.config import read_yaml
    from exort.operator_io.control_client import send_command

    path = directory / "ctl" / "ctl.sock"
    watch = _SessionWatch(path, time.monotonic() + timeout_s, timeout_s, 1.0 / rate_hz)
    fresh_cycles = int(read_yaml(SAFETY_BASE)["monitors"]["stale_cycles"])
    if inject is not None:
        watch.wait_for("RUNNING")
        inject()
    watch.wait_for("FAULT")
    for _ in range(RESET_ATTEMPTS):
        watch.wait_until_fresh(fresh_cycles)
        reply: dict[str, Any] = send_command("reset", path, timeout=30.0)  # the driver fault-resets first
        # a late cycle or late TPDOs in the very cycle the reset is applied (under the VM's TCG) refuse it,
        # rightly, naming that cause; the operator then tries again once the state is fresh again
        if reply["ok"] or not reply.get("reason", "").startswith(TRANSIENT_REFUSALS):
            return reply
    return reply


@dataclass
class _SessionWatch:
    """The session's status through ``exort ctl``'s socket at ``path``, looked at once a ``period`` [s]
    until ``deadline`` (``time.monotonic()``)."""

    path: Path
    deadline: float
    timeout_s: float
    period: float

    def status(self) -> dict[str, Any] | None:
        from exort.operator_io.control_client import send_command
        from hal.errors import HalError

        try:
            return send_command("status", self.path)["status"]  # type: ignore[no-any-return]
        except (HalError, OSError):  # not served yet
            return None

    def wait_for(self, state: str) -> None:
        last: object = None
        while time.monotonic() < self.deadline:
            now = self.status()
            last = "no session" if now is None else now["state"]
            if last == state:
                return
            time.sleep(self.period)
        raise AssertionError(f"the session did not reach {state} within {self.timeout_s:g} s (last: {last})")

    def wait_until_fresh(self, fresh_cycles: int) -> None:
        """Until nothing but the drive fault has persisted for ``fresh_cycles`` cycles in a row."""
        persisting: list[str] = []
        fresh_since: int | None = None
        while time.monotonic() < self.deadline:
            now = self.status()
            assert now is not None, "the session ended before the reset"
            persisting = now["persisting"]
            if not all(p.startswith("drive_fault") for p in persisting):
                fresh_since = None
            elif fresh_since is None:
                fresh_since = now["cycle"]
            elif now["cycle"] - fresh_since >= fresh_cycles:
                return
            time.sleep(self.period)
        raise AssertionError(f"causes other than the drive fault persist: {persisting}")


def session_diagnosis(directory: Path) -> str:
    """What a failed CAN session test needs to say, from the session's summary JSON (if it was written):
    the safety events (faults, refused resets with their reasons) and the driver's counters and events."""
    import json

    path = directory / "s.json"
    if not path.exists():
        return "no summary JSON was written"
    summary = json.loads(path.read_text())
    lines = [f"outcome: {summary.get('outcome')}"]
    for e in summary.get("safety", {}).get("events", []):
        if e["kind"] != "transition" or e["event"] == "reset":
            lines.append(f"  safety cycle {e['cycle']} {e['kind']} {e.get('event') or ''} {e.get('cause') or ''} "
                         f"{e['before']}->{e['after']}: {e['message']}")
    can_summary = dict(summary.get("can", {}))
    events = can_summary.pop("events", [])
    lines.append(f"  can: {can_summary}")
    lines.extend(f"  can event: {e}" for e in events)
    return "\n".join(lines)


def check_drive_fault_session(directory: Path, reset_reply: dict[str, Any], *, joint: str = "elbow_flexion",
                              node: int = 4, emcy_code: int = 0x2310) -> dict[str, Any]:
    """Assert what a session with an EMCY drive fault on ``node`` (``joint``) must show, from its summary JSON,
    its record and its bus capture; returns the summary.

    - the summary: one fault, ``drive_fault`` on ``joint`` while RUNNING, reaction ``stop0``; the drive's
      EMCY and its reset in the ``can`` section; the operator's reset accepted (FAULT -> SAFE_OFF) and every
      drive's power stage off at the end, the faulted one fault-reset (SWITCH ON DISABLED);
    - the record (one row per cycle): the fault flag first shows in the fault's cycle, and from that cycle to
      the reset the command is torque off with brakes (zero torque written);
    - the capture: the EMCY frame, quick stop (0x0002) to the other drives, the fault-reset edge (0x0080) to
      the faulted one.
    """
    try:
        return _check_drive_fault_session(directory, reset_reply, joint, node, emcy_code)
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{session_diagnosis(directory)}") from None


def _check_drive_fault_session(directory: Path, reset_reply: dict[str, Any], joint: str, node: int,
                                emcy_code: int) -> dict[str, Any]:
    import json

    from exort.records.record import read_record
    from exort.telemetry.ring import ACTIONS
    from hal.types import JointStatus

    assert reset_reply["ok"] and (reset_reply["before"], reset_reply["after"]) == ("FAULT", "SAFE_OFF"), reset_reply
    summary = json.loads((directory / "s.json").read_text())
    assert summary["backend"] == "can_motor", summary["backend"]
    assert summary["outcome"] == "stopped: operator stop (SIGTERM)", summary["outcome"]
    events = summary["safety"]["events"]
    faults = [e for e in events if e["kind"] == "fault"]
    assert [(f["cause"], f["joint"], f["reaction"], f["before"], f["after"]) for f in faults] == [
        ("drive_fault", joint, "stop0", "RUNNING", "FAULT")], faults
    fault_cycle = faults[0]["cycle"]
    resets = [e for e in events if e["event"] == "reset" and e["kind"] == "transition"]
    assert len(resets) == 1 and resets[0]["source"] == "ctl", resets
    reset_cycle = resets[0]["cycle"]
    assert summary["safety"]["final_state"] == "SAFE_OFF", summary["safety"]
    can_summary = summary["can"]
    assert any(e.startswith(f"emcy: node {node}: EMCY 0x{emcy_code:04X}") for e in can_summary["events"]), can_summary
    assert any(e.startswith(f"emcy_reset: node {node}:") for e in can_summary["events"]), can_summary
    assert can_summary["drive_states"][joint] == "SWITCH ON DISABLED", can_summary["drive_states"]
    assert all(s in ("SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON")
               for s in can_summary["drive_states"].values()), can_summary["drive_states"]
    assert can_summary["bus_state"] == "ACTIVE" and can_summary["malformed_frames"] == 0, can_summary
    assert can_summary["cycles"] >= summary["cycles"] > reset_cycle > fault_cycle, (can_summary, summary["cycles"])

    labels, rows = read_record(directory / "record")
    col = {name: k for k, name in enumerate(labels)}
    by_cycle = {int(r[col["cycle"]]): r for r in rows}
    flag = int(JointStatus.DRIVE_FAULT)
    first_flagged = min(c for c, r in by_cycle.items() if int(r[col[f"status.{joint}"]]) & flag)
    assert first_flagged == fault_cycle, (first_flagged, fault_cycle)  # detected in the cycle that shows it
    torque_off = float(ACTIONS.index("torque_off"))
    tau = [col[name] for name in labels if name.startswith("tau.")]
    for c in range(fault_cycle, reset_cycle + 1):  # the reaction's command from the fault's cycle on
        assert by_cycle[c][col["action"]] == torque_off and not by_cycle[c][tau].any(), (c, by_cycle[c][tau])

    frames = list(can.LogReader(str(directory / "bus.log")))
    data = [(m.arbitration_id, bytes(m.data)) for m in frames]
    emcy_frames = [d for cob, d in data if cob == 0x080 + node and d[:2] == emcy_code.to_bytes(2, "little")]
    assert emcy_frames and all(len(d) == 8 and d[2] & 0x01 for d in emcy_frames), "no EMCY frame in the capture"
    others = [0x200 + n for n in range(1, 6) if n != node]
    assert all((cob, bytes([0x02, 0x00, 0x00, 0x00])) in data for cob in others), "no quick stop to the others"
    assert any(cob == 0x200 + node and d[:2] == bytes([0x80, 0x00]) for cob, d in data), "no fault reset edge"
    return summary


def record_controlwords(r: Rig, *nodes: int) -> dict[int, list[bytes]]:
    """From now on, the controlword bytes of every RPDO the driver sends to ``nodes`` (the RPDO's first two)."""
    bus = r.drv.bus
    assert bus is not None
    send = bus.send
    words: dict[int, list[bytes]] = {node: [] for node in nodes}

    def recording_send(msg: can.Message, timeout: float | None = None) -> None:
        send(msg, timeout)
        if msg.arbitration_id - 0x200 in words:
            words[msg.arbitration_id - 0x200].append(bytes(msg.data[:2]))

    bus.send = recording_send  # type: ignore[method-assign]
    return words


def config_with(tmp_path: Path, **edits: str) -> Path:
    """The virtual deploy config with text replaced (``old=new`` pairs)."""
    text = VIRTUAL.read_text()
    for old, new in edits.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "deploy.yaml"
    path.write_text(text)
    return path
