"""What bring-up's SDO configuration asks of one drive, as data: the objects, their values, and per object
the drive profile's rule (write it, read and compare it, or skip it).

``parameter_settings`` is the one list that bring-up (``bringup._SdoConfiguration``) carries out and that
``exort check`` prints (``drive_plan``), so the printed plan is what a drive will be asked to do. Units:
drive units (counts, mN·m, mA, ‰, µs, ms), converted here from the SI deploy config. Start-up only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from drivers.can_motor import objects as ob
from drivers.can_motor.config import DeployConfig, DriveConfig
from drivers.can_motor.objects import OperatingMode
from drivers.can_motor.profile import Rule

#: the 0x1018 identity subindices by name
IDENTITY_NAMES = {1: "vendor id", 2: "product code", 3: "revision", 4: "serial number"}
#: the motor data that a read with value 0 takes from the drive rather than compares
_TAKEN = (ob.RATED_TORQUE, ob.RATED_CURRENT)


@dataclass(frozen=True, slots=True)
class Setting:
    """One object that bring-up sets: ``index:sub`` packed as ``fmt`` (``struct``), the value in drive units,
    what it is, the rule for it on this drive and why that rule (for the plan)."""

    index: int
    sub: int
    fmt: str
    value: int
    what: str
    rule: Rule = Rule.WRITE
    why: str = ""

    @property
    def address(self) -> str:
        return f"0x{self.index:04X}:{self.sub:02X}"

    def describe(self) -> str:
        """One line of the plan."""
        why = f" ({self.why})" if self.why else ""
        if self.rule is Rule.SKIP:
            return f"skip  {self.address} {self.what}{why}"
        if self.rule is Rule.CHECK:
            must = f", must be {self.value}" if self.value or self.index not in _TAKEN else ""
            return f"read  {self.address} {self.what}{must}{why}"
        value = f"0x{self.value:08X}" if self.index == ob.CONSUMER_HEARTBEAT else str(self.value)
        return f"write {self.address} {self.what} = {value}{why}"


def parameter_settings(config: DeployConfig, d: DriveConfig) -> list[Setting]:
    """The parameters of step 2 for drive ``d``, in the order bring-up sets them (after the PDOs)."""
    s, master = d.scaling, config.master
    counts = abs(s.rad_per_count)
    items = [
        Setting(ob.PRODUCER_HEARTBEAT, 0, "H", d.heartbeat_ms, "producer heartbeat time [ms]"),
        Setting(ob.CONSUMER_HEARTBEAT, 1, "I", master.node_id << 16 | master.drive_consumer_ms,
                f"consumer heartbeat: master node {master.node_id}, {master.drive_consumer_ms} ms"),
        Setting(ob.COMM_CYCLE_PERIOD, 0, "I", round(config.period_s * 1e6), "communication cycle period [µs]"),
    ]
    if d.write_motor_data:
        items += [Setting(ob.RATED_TORQUE, 0, "I", s.rated_torque_mnm, "motor rated torque [mN·m]"),
                  Setting(ob.RATED_CURRENT, 0, "I", s.rated_current_ma, "motor rated current [mA]")]
    elif d.rated_torque_from_drive:
        items.append(Setting(ob.RATED_TORQUE, 0, "I", 0, "motor rated torque [mN·m]", Rule.CHECK,
                             "taken as the unit of every torque in ‰"))
    else:
        items.append(Setting(ob.RATED_TORQUE, 0, "I", s.rated_torque_mnm, "motor rated torque [mN·m]", Rule.CHECK,
                             "the drive's own motor data: the unit of every torque in ‰"))
    if not d.write_motor_data:
        items.append(Setting(ob.RATED_CURRENT, 0, "I", 0, "motor rated current [mA]", Rule.CHECK,
                             "taken and reported: the unit of 0x6078 current in ‰"))
    items += [
        Setting(ob.MODES_OF_OPERATION, 0, "b", int(d.mode), f"modes of operation ({d.mode.name})", Rule.WRITE,
                "then 0x6061 read back until it shows the mode"),
        Setting(ob.MAX_TORQUE, 0, "H", d.max_torque_permille, "max torque [‰]"),
        Setting(ob.QUICK_STOP_OPTION, 0, "h", d.quick_stop_option, "quick stop option code"),
        Setting(ob.QUICK_STOP_DECELERATION, 0, "I", round(d.quick_stop_deceleration / counts),
                "quick stop deceleration [counts/s²]"),
        Setting(ob.ABORT_CONNECTION_OPTION, 0, "h", d.abort_connection_option, "abort connection option code"),
        Setting(ob.FOLLOWING_ERROR_WINDOW, 0, "I", round(d.following_error_window / counts),
                "following error window [counts]"),
    ]
    return [_ruled(x, d) for x in items]


def _ruled(x: Setting, d: DriveConfig) -> Setting:
    """``x`` with the rule of ``d``'s profile (and the mode) for its object."""
    profile = d.profile
    if x.index == ob.FOLLOWING_ERROR_WINDOW and d.mode is OperatingMode.CST:
        return _with(x, Rule.SKIP, "a position loop's window: not in CST")
    rule = profile.rule(x.index)
    if rule is Rule.SKIP:
        return _with(x, rule, f"absent on profile {profile.name}")
    if rule is Rule.CHECK and x.rule is Rule.WRITE:
        return _with(x, rule, f"read-only on profile {profile.name}")
    return x


def _with(x: Setting, rule: Rule, why: str) -> Setting:
    return replace(x, rule=rule, why=why)


def drive_plan(config: DeployConfig, d: DriveConfig) -> list[str]:
    """What bring-up will ask of drive ``d``, one line a step, for ``exort check``."""
    t = config.timeouts_of(d)
    lines = [f"{d.label}, profile {d.profile.name} ({d.profile.family}), mode {d.mode.name}",
             f"  NMT reset communication; boot-up within {t.boot:g} s",
             f"  read  0x1000:00 device type, must be profile {ob.PROFILE_402}"]
    lines += [f"  read  0x1018:{sub:02X} {IDENTITY_NAMES[sub]}, must be 0x{value:08X}" for sub, value in d.identity]
    for kind, layouts in (("RPDO", d.rpdos), ("TPDO", d.tpdos)):
        for k, p in enumerate(layouts):
            lines.append(f"  map   {kind}{k + 1} COB-ID 0x{p.cob_id:03X}, transmission type {p.transmission_type}: "
                         f"{', '.join(p.names)}")
    lines += [f"  {x.describe()}" for x in parameter_settings(config, d)]
    lines += [f"  NMT start; OPERATIONAL heartbeat within {t.nmt_start:g} s",
              f"  enable up to SWITCHED ON, each CiA 402 transition within {t.enable_step:g} s (SDO timeout "
              f"{t.sdo:g} s)"]
    return lines
