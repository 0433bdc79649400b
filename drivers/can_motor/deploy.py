"""The CAN deploy config: one mapping (``configs/deploy/*.yaml``) read into ``config.DeployConfig``.

``parse_deploy`` reads a ``hal.config_section.Section`` (parsing the file is the caller's: exort's
``read_yaml``), so a typo, a wrong type or a bad value is one line naming the file and the key.
``drive_defaults`` holds keys that every entry of ``drives`` may override. Besides each key, it checks
what the driver cannot: unique node ids, heartbeat timeouts longer than the heartbeat periods, the
drives' consumer time against the master's heartbeat gap, one operating mode for all drives (and, when
the caller says which commands it writes, a mode that takes them), the 0x605A quick-stop and 0x6007
abort-connection options, PDO layouts that fit a frame, each drive's ``profile`` (``profile.DriveProfile``:
a family exort cannot drive is refused, saying what is missing), max torques within the robot's peak torques
(``TorquePeaks``), and (unless told not to) that the bus load fits the configured share. Units: the
config's (Hz, ms, N·m, ‰ of the rated torque). Start-up only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivers.can_motor.config import (
    COMPACT_RPDO,
    COMPACT_TPDO,
    EDS_DIR,
    BrakeCommand,
    BusConfig,
    DeployConfig,
    DriveConfig,
    EStopConfig,
    MasterConfig,
    Timeouts,
    pdo_layouts,
)
from drivers.can_motor.objects import OperatingMode
from drivers.can_motor.pdo import PdoLayout
from drivers.can_motor.profile import GENERIC, DriveProfile, Rule, load_profile
from drivers.can_motor.units import JointScaling
from hal.config_section import Section
from hal.errors import ConfigError
from hal.types import CommandMode, FloatArray

BITRATES = (125_000, 250_000, 500_000, 800_000, 1_000_000)
INTERFACES = ("socketcan", "virtual", "pcan", "kvaser", "slcan", "ixxat", "vector", "gs_usb")
BRAKE_COMMANDS = ("quick_stop", "disable_operation", "disable_voltage")
#: what a drive's 0x6077 torque actual value measures: the motor's torque (from its current), or a link-side
#: joint torque sensor's reading (the interaction observer then leaves the joint's friction out)
TORQUE_SOURCES = ("motor", "joint_sensor")
_T = Timeouts()  # the defaults


@dataclass(frozen=True, slots=True)
class TorquePeaks:
    """The robot's peak torque per joint [N·m] and the file they come from (as errors name it)."""

    torque: dict[str, float]
    source: str

    @classmethod
    def of(cls, joint_names: Sequence[str], torque_peak: FloatArray, source: str) -> TorquePeaks:
        return cls({str(n): float(t) for n, t in zip(joint_names, torque_peak, strict=True)}, source)


def parse_deploy(top: Section, *, enforce_bus_load: bool = True, joint_names: Sequence[str] | None = None,
                 peaks: TorquePeaks | None = None, command_mode: CommandMode | None = None) -> DeployConfig:
    """The deploy config of the mapping ``top`` (the whole file; its EDS files are looked up beside it).

    Args:
        enforce_bus_load: refuse a config whose bus load at its rate exceeds ``bus.max_load``.
        joint_names: the robot's joints; the drives must name exactly these, in this order.
        peaks: no drive's max torque may exceed its joint's peak torque.
        command_mode: the one kind of command the caller writes (``exort run``: torque); a drive whose
            operating mode takes another (CSV velocity, CSP position) is refused at its ``mode`` key, so
            that a mismatch is a load-time error, not a ``ValueError`` out of the first ``write()``.

    Raises:
        ConfigError: naming the file and the key.
    """
    file = Path(top.file)
    name = top.take("name", str, file.stem)
    top.take("description", str, "")
    bus = _bus(top.section("bus"))
    rate = top.number("rate_hz", lo=1.0, hi=10_000.0)
    _scheduler_rate_agrees(top, rate)
    brake: BrakeCommand = top.choice("brake_command", BRAKE_COMMANDS, "quick_stop")  # type: ignore[assignment]
    master = _master(top.section("master", {}), rate)
    timeouts = _timeouts(top.section("timeouts", {}))
    estop = _estop(top.section("estop")) if top.has("estop") else None
    defaults = top.section("drive_defaults", {})
    drive_secs = top.sections("drives")
    top.done()
    if not drive_secs:
        raise ConfigError("at least one drive is needed", file=top.file, key="drives")
    drives = tuple(_drive(_Merged(sec, defaults), file.parent, peaks, brake=brake, command_mode=command_mode)
                   for sec in drive_secs)
    defaults.done()
    _check(top.file, drives, master)
    _nmt_start_after_a_heartbeat(top.file, drives, timeouts)
    config = DeployConfig(name=name, bus=bus, rate_hz=rate, drives=drives, master=master, timeouts=timeouts,
                          brake_command=brake, estop=estop, source=top.file)
    if joint_names is not None and config.joint_names != list(joint_names):
        raise ConfigError(f"drives name joints {config.joint_names}; the robot's are {list(joint_names)} "
                          "(same names, same order)", file=top.file, key="drives")
    if enforce_bus_load:
        from drivers.can_motor.busload import plan_bus_load

        plan = plan_bus_load(config)
        if not plan.fits:
            raise ConfigError(plan.refusal() + " (see `exort check`)", file=top.file, key="rate_hz")
    return config


def _scheduler_rate_agrees(top: Section, rate: float) -> None:
    """``scheduler`` belongs to ``exort run`` (pacing); its rate, when given, must be the SYNC rate."""
    if not top.has("scheduler"):
        return
    sched_rate = top.section("scheduler").number("rate_hz", None)  # its other keys are exort run's
    if sched_rate is not None and sched_rate != rate:
        raise top.error("scheduler", f"scheduler.rate_hz {sched_rate:g} differs from rate_hz {rate:g}: the "
                                     "control loop must run at the SYNC rate")


def _bus(sec: Section) -> BusConfig:
    interface = sec.choice("interface", INTERFACES)
    channel = sec.take("channel", (str, int))
    bitrate = sec.take("bitrate", int, 1_000_000)
    if bitrate not in BITRATES:
        raise sec.error("bitrate", f"{bitrate} is not a CANopen bitrate ({', '.join(map(str, BITRATES))})")
    max_load = sec.number("max_load", 0.70, lo=0.05, hi=1.0)
    sync = sec.choice("sync", ("master", "kernel"), "master")
    if sync == "kernel" and interface != "socketcan":
        raise sec.error("sync", f"SYNC from the kernel's broadcast manager needs interface socketcan, not {interface}")
    sec.done()
    return BusConfig(interface=interface, channel=str(channel), bitrate=bitrate, max_load=max_load,
                     sync=sync)  # type: ignore[arg-type]


def _master(sec: Section, rate_hz: float) -> MasterConfig:
    """The ``master`` section. The drives' consumer time (0x1016) must outlast the longest gap between two of
    the master's heartbeats: while active they go out from ``read()``, at most once a cycle, so every
    ``max(heartbeat_ms, period)``, and a cycle may come up to one period late (send jitter)."""
    node_id = sec.take("node_id", int, 0x7F)
    if not 1 <= node_id <= 127:
        raise sec.error("node_id", f"{node_id} is not a node id (1-127)")
    hb = sec.take("heartbeat_ms", int, 20)
    consumer = sec.take("drive_consumer_ms", int, 100)
    if not 1 <= hb <= 65535:
        raise sec.error("heartbeat_ms", f"{hb} ms is outside 1-65535")
    period_ms = 1000.0 / rate_hz
    gap_ms = max(hb, period_ms) + period_ms
    if consumer > 65535:
        raise sec.error("drive_consumer_ms", f"{consumer} ms is outside 1-65535")
    if not consumer > gap_ms:
        raise sec.error("drive_consumer_ms", (
            f"{consumer} ms must exceed max(master.heartbeat_ms {hb}, the period 1000/rate_hz {period_ms:g}) + one "
            f"period = {gap_ms:g} ms: while active the master's heartbeat goes out at most once a cycle, and a cycle "
            "one period late would make every drive declare the master lost"))
    sec.done()
    return MasterConfig(node_id=node_id, heartbeat_ms=hb, drive_consumer_ms=consumer)


def _timeouts(sec: Section) -> Timeouts:
    t = Timeouts(
        boot=sec.number("boot", _T.boot, lo=0.01, hi=60.0),
        sdo=sec.number("sdo", _T.sdo, lo=0.001, hi=10.0),
        nmt_start=sec.number("nmt_start", _T.nmt_start, lo=0.01, hi=60.0),
        enable_step=sec.number("enable_step", _T.enable_step, lo=0.001, hi=10.0),
        tpdo_deadline=sec.number("tpdo_deadline", _T.tpdo_deadline, lo=0.05, hi=1.0),
    )
    sec.done()
    return t


#: 0x1018's subindices by their deploy keys
IDENTITY_KEYS = {"vendor_id": 1, "product_code": 2, "revision": 3, "serial": 4}


def _identity(sec: Section) -> tuple[tuple[int, int], ...]:
    """The drive's identity (0x1018) that bring-up checks: any of vendor_id, product_code, revision, serial."""
    pairs = []
    for key, sub in IDENTITY_KEYS.items():
        if sec.has(key):
            value = sec.take(key, int)
            if not 0 <= value <= 0xFFFFFFFF:
                raise sec.error(key, f"{value} is not an UNSIGNED32")
            pairs.append((sub, value))
    sec.done()
    return tuple(pairs)


def _drive_timeouts(sec: Section, who: str) -> tuple[tuple[str, float], ...]:
    """A drive's own bring-up timeouts [s] (brake release and DC-bus precharge can take over a second, a
    drive's start-up after NMT start as long); every error names the drive ``who``."""
    limits = {"boot": (0.01, 60.0), "sdo": (0.001, 10.0), "nmt_start": (0.01, 60.0), "enable_step": (0.001, 10.0)}
    own = []
    for name, (lo, hi) in limits.items():
        if sec.has(name):
            v = sec.data[name]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:  # NaN too
                raise sec.error(name, f"{v!r} is not a time in [{lo}, {hi}] s ({who})")
            own.append((name, float(v)))
    unknown = sorted(str(k) for k in sec.data if k not in limits)
    if unknown:
        raise sec.error(unknown[0], f"unknown key ({who}: a drive's own timeouts are {', '.join(limits)})")
    return tuple(own)


def _estop(sec: Section) -> EStopConfig:
    cob = sec.take("cob_id", int)
    payload = sec.take("payload", list)
    sec.done()
    if not 0 < cob <= 0x7FF:
        raise sec.error("cob_id", f"0x{cob:X} is not an 11-bit COB-ID")
    if len(payload) > 8 or not all(isinstance(b, int) and 0 <= b <= 255 for b in payload):
        raise sec.error("payload", "expected up to 8 bytes (integers 0-255)")
    return EStopConfig(cob_id=cob, payload=bytes(payload))


class _Merged:
    """A drive's key from its own section, else from ``drive_defaults``; errors name where it is set."""

    def __init__(self, own: Section, defaults: Section) -> None:
        self.own = own
        self.defaults = defaults
        self.joint: str = own.take("joint", str)

    def pick(self, name: str) -> Section:
        if self.own.has(name):
            if self.defaults.has(name):
                self.defaults.take(name, object)  # overridden here: not an unknown key of the defaults
            return self.own
        return self.defaults if self.defaults.has(name) else self.own

    def take(self, name: str, kind: Any, *default: Any) -> Any:
        return self.pick(name).take(name, kind, *default)

    def number(self, name: str, *default: Any, lo: float = float("-inf"), hi: float = float("inf")) -> float:
        return self.pick(name).number(name, *default, lo=lo, hi=hi)

    def error(self, name: str, message: str) -> ConfigError:
        return self.pick(name).error(name, message)

    def bad(self, name: str, message: str) -> ConfigError:
        """An error about ``name`` where it is set (this drive or ``drive_defaults``), naming the drive."""
        return self.error(name, f"{message} ({f'inherited by {self.own.path}, ' if self.inherited(name) else ''}"
                                f"{self.joint})")

    def inherited(self, name: str) -> bool:
        """Whether the drive takes ``name`` from ``drive_defaults``."""
        return not self.own.has(name) and self.defaults.has(name)


def _drive(m: _Merged, base: Path, peaks: TorquePeaks | None = None, *, brake: str = "quick_stop",
           command_mode: CommandMode | None = None) -> DriveConfig:
    sec = m.own
    node_id = sec.take("node_id", int)
    if not 1 <= node_id <= 127:
        raise sec.error("node_id", f"{node_id} is not a node id (1-127)")
    mode = _mode(m, command_mode)
    eds_name = m.take("eds", str, "exort_cia402_drive.eds")
    eds = next((c for c in (base / eds_name, EDS_DIR / eds_name) if c.is_file()), None)
    if eds is None:
        raise m.error("eds", f"EDS file {eds_name!r} not found beside the config or in {EDS_DIR}")
    rated = m.take("rated_torque", (float, str))
    if isinstance(rated, str) and rated != "drive":
        raise m.bad("rated_torque", f"expected a number [N·m] or 'drive' (the drive's 0x6076), got {rated!r}")
    from_drive = rated == "drive"
    scaling = _scaling(m, from_drive)
    hb = m.take("heartbeat_ms", int, 20)
    hb_timeout = m.take("heartbeat_timeout_ms", int, 60)
    if not 1 <= hb <= 65535:
        raise m.error("heartbeat_ms", f"{hb} ms is outside 1-65535")
    if hb_timeout <= hb:
        raise m.error("heartbeat_timeout_ms", f"{hb_timeout} ms must exceed the drive's heartbeat_ms ({hb})")
    max_torque = m.take("max_torque_permille", int, 3000)
    if not 0 < max_torque <= 32767:
        raise m.error("max_torque_permille", f"{max_torque} is outside 1-32767 ‰")
    peak = peaks.torque.get(m.joint) if peaks is not None else None
    if peaks is not None and peak is not None and not from_drive:  # else checked at bring-up
        _max_torque_within_peak(m, max_torque, scaling, peaks)
    qs, abort = _stop_options(m, brake)
    rx, tx = _pdos(m, node_id, mode)
    profile = _profile(m, base, mode, rx, tx)
    write_motor_data = m.take("write_motor_data", bool, False)
    fixed = sorted(i for i in (0x6075, 0x6076) if profile.rule(i) is not Rule.WRITE)
    if write_motor_data and from_drive:
        raise m.bad("write_motor_data", "rated_torque: drive reads the motor data; there is none to write")
    if from_drive and profile.rule(0x6076) is Rule.SKIP:
        raise m.bad("rated_torque", f"profile {profile.name} has no 0x6076 to read the rated torque from")
    if write_motor_data and fixed:
        raise m.bad("write_motor_data", f"profile {profile.name}: {', '.join(f'0x{i:04X}' for i in fixed)} "
                                        "cannot be written on this drive (absent or read-only)")
    source = m.take("torque_source", str, "motor")
    if source not in TORQUE_SOURCES:
        raise m.bad("torque_source", f"{source!r} is not one of {', '.join(TORQUE_SOURCES)}")
    drive = DriveConfig(
        joint=m.joint, node_id=node_id, mode=mode, scaling=scaling, eds=eds, rpdos=rx, tpdos=tx,
        heartbeat_ms=hb, heartbeat_timeout_ms=hb_timeout, max_torque_permille=max_torque,
        quick_stop_option=qs, abort_connection_option=abort,
        quick_stop_deceleration=m.number("quick_stop_deceleration", 20.0, lo=1e-3),
        following_error_window=m.number("following_error_window", 0.05, lo=1e-6),
        write_motor_data=write_motor_data, profile=profile, rated_torque_from_drive=from_drive, peak_torque=peak,
        identity=_identity(sec.section("identity", {})),
        own_timeouts=_drive_timeouts(sec.section("timeouts", {}), f"node {node_id} ({m.joint})"),
        joint_torque_sensor=source == "joint_sensor",
    )
    sec.done()
    return drive


def _profile(m: _Merged, base: Path, mode: OperatingMode, rx: tuple[PdoLayout, ...],
             tx: tuple[PdoLayout, ...]) -> DriveProfile:
    """The drive's family profile (a file beside the config, else ``profiles/<name>.yaml``), refused when exort
    cannot drive it as configured (``DriveProfile.refusal``)."""
    name = m.take("profile", str, GENERIC)
    try:
        profile = load_profile(name, base)
    except ConfigError as exc:
        raise m.bad("profile", str(exc)) from None
    why = profile.refusal(mode, len(rx), len(tx), max(len(p.entries) for p in (*rx, *tx)))
    if why is not None:
        raise m.bad("profile", why)
    return profile


def _mode(m: _Merged, command_mode: CommandMode | None) -> OperatingMode:
    mode_name = m.take("mode", str, "CST")
    if mode_name not in OperatingMode.__members__:
        raise m.error("mode", f"{mode_name!r} is not one of {', '.join(OperatingMode.__members__)}")
    mode = OperatingMode[mode_name]
    if command_mode is not None and mode.command_mode is not command_mode:
        fit = next(o for o in OperatingMode if o.command_mode is command_mode)
        raise m.bad("mode", f"mode {mode_name} takes {mode.command_mode.value} commands, but exort run writes "
                            f"{command_mode.value} commands only: use mode {fit.name}")
    return mode


def _scaling(m: _Merged, from_drive: bool) -> JointScaling:
    """Encoder, gear and torque units; every value ``JointScaling`` refuses is refused here, under its key. With
    ``rated_torque: drive`` the rated torque is the drive's (0x6076, read at bring-up): 1 N·m until then."""
    counts_per_rev = m.take("counts_per_rev", int, 16384)
    if counts_per_rev <= 0:
        raise m.bad("counts_per_rev", f"counts_per_rev must be > 0, got {counts_per_rev}")
    gear_ratio = m.number("gear_ratio", lo=1e-3)
    direction = m.take("direction", int, 1)
    if direction not in (1, -1):
        raise m.bad("direction", f"direction must be +1 or -1, got {direction}")
    return JointScaling(
        counts_per_rev=counts_per_rev,
        gear_ratio=gear_ratio,
        direction=direction,
        zero_offset=m.number("zero_offset", 0.0),
        rated_torque=1.0 if from_drive else m.number("rated_torque", lo=1e-6),
        torque_constant=m.number("torque_constant", lo=1e-6),
    )


def _stop_options(m: _Merged, brake: str) -> tuple[int, int]:
    """The quick-stop option (0x605A) and the abort-connection option (0x6007)."""
    qs = m.take("quick_stop_option", int, 2)
    if qs not in (0, 1, 2, 5, 6):
        raise m.error("quick_stop_option", f"0x605A option {qs} is not one the emulator and driver support "
                                           "(0, 1, 2, 5, 6)")
    if qs in (5, 6) and brake == "quick_stop":
        raise m.bad("quick_stop_option", f"0x605A option {qs} keeps the drive powered in QUICK STOP ACTIVE after "
                    "its ramp, so with brake_command quick_stop a category 0 or 1 stop would end powered, not braked: "
                    "use option 0, 1 or 2, or another brake_command")
    abort = m.take("abort_connection_option", int, 3)
    if abort not in (0, 1, 2, 3):
        raise m.error("abort_connection_option", f"0x6007 option {abort} is not 0-3")
    return qs, abort


def _pdos(m: _Merged, node_id: int, mode: OperatingMode) -> tuple[tuple[PdoLayout, ...], tuple[PdoLayout, ...]]:
    rpdo_tt = m.take("rpdo_transmission", str, "sync")
    if rpdo_tt not in ("sync", "event"):
        raise m.error("rpdo_transmission", f"{rpdo_tt!r} is not 'sync' or 'event'")
    pdo_sec = m.pick("pdo").section("pdo", {})
    rpdos = pdo_sec.take("rpdo", list, [list(COMPACT_RPDO)])
    tpdos = pdo_sec.take("tpdo", list, [list(COMPACT_TPDO)])
    pdo_sec.done()
    try:
        return pdo_layouts(node_id, mode, rpdos, tpdos, rpdo_event_driven=rpdo_tt == "event")
    except (ValueError, TypeError) as exc:
        raise pdo_sec.error("rpdo/tpdo", str(exc)) from None


def _max_torque_within_peak(m: _Merged, permille: int, scaling: JointScaling, peaks: TorquePeaks) -> None:
    """Refuse a max torque (0x6072, ‰ of the rated torque at the motor) beyond the joint's peak torque.

    ``rated_torque`` itself is only the drive's unit for ‰ values: a motor rated above the joint's
    continuous torque is fine so long as the max torque stays within the peak (the supervisor's i²t budget
    holds the continuous rating).
    """
    joint = m.joint
    peak = peaks.torque[joint]
    unit = scaling.gear_ratio * scaling.rated_torque  # N·m at the joint per 1000 ‰
    max_nm = permille * unit / 1000.0
    if max_nm <= peak * (1.0 + 1e-9):
        return
    most = math.floor(peak * 1000.0 / unit + 1e-9)
    fix = f"at most {most} ‰" if most >= 1 else "even 1 ‰ exceeds it: lower rated_torque"
    inherited = f" (inherited by {m.own.path})" if m.inherited("max_torque_permille") else ""
    raise m.error("max_torque_permille", f"{permille} ‰ = {max_nm:g} N·m exceeds {joint}'s peak torque {peak:g} N·m "
                                         f"({peaks.source}): {permille} ‰ of rated_torque {scaling.rated_torque:g} N·m "
                                         f"× gear_ratio {scaling.gear_ratio:g}; {fix}{inherited}")


def _nmt_start_after_a_heartbeat(file: str, drives: tuple[DriveConfig, ...], timeouts: Timeouts) -> None:
    """Each drive's NMT start timeout (its own, else the deploy's) must exceed its heartbeat period: step 3
    waits for a heartbeat that says OPERATIONAL, and the first may come one period after the start."""
    for i, d in enumerate(drives):
        own = dict(d.own_timeouts).get("nmt_start")
        wait = timeouts.nmt_start if own is None else own
        if wait * 1000.0 <= d.heartbeat_ms:
            raise ConfigError(f"{wait:g} s does not exceed {d.label}'s heartbeat_ms {d.heartbeat_ms}: its OPERATIONAL "
                              "heartbeat may come only after it", file=file,
                              key="timeouts.nmt_start" if own is None else f"drives[{i}].timeouts.nmt_start")


def _check(file: str, drives: tuple[DriveConfig, ...], master: MasterConfig) -> None:
    seen: dict[int, str] = {}
    joints: set[str] = set()
    for i, d in enumerate(drives):
        key = f"drives[{i}]"
        if d.node_id in seen:
            raise ConfigError(f"node id {d.node_id} is used by {seen[d.node_id]} and {d.joint}", file=file, key=key)
        if d.node_id == master.node_id:
            raise ConfigError(f"node id {d.node_id} is the master's (master.node_id)", file=file, key=key)
        if d.joint in joints:
            raise ConfigError(f"joint {d.joint!r} has two drives", file=file, key=key)
        if d.mode is not drives[0].mode:
            raise ConfigError(f"{d.joint} runs {d.mode.name} but {drives[0].joint} runs {drives[0].mode.name}; "
                              "a JointCommand carries one mode, so all drives must share it", file=file, key=key)
        seen[d.node_id] = d.joint
        joints.add(d.joint)
