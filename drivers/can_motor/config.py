"""The deploy configuration as plain data objects (read by ``drivers.can_motor.deploy``).

Times are in seconds unless the name says ``_ms`` (CANopen objects 0x1016/0x1017 count milliseconds).
``DriveConfig.rpdos`` / ``tpdos`` are the PDO layouts the master writes into the drive at bring-up.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from importlib.resources import files
from pathlib import Path
from typing import Literal

from drivers.can_motor.objects import OperatingMode, rpdo_cob, tpdo_cob
from drivers.can_motor.pdo import EVENT_DRIVEN, SYNC_EVERY, TARGET_OBJECT, PdoLayout, layout
from drivers.can_motor.profile import GENERIC, DriveProfile, load_profile
from drivers.can_motor.units import JointScaling

EDS_DIR = Path(str(files("drivers.can_motor") / "eds"))  # package data
DEFAULT_EDS = EDS_DIR / "exort_cia402_drive.eds"

#: what ``JointCommand(brake=True)`` makes every drive do
BrakeCommand = Literal["quick_stop", "disable_operation", "disable_voltage"]


#: why drives on python-can's ``virtual`` interface go unanswered across processes, and what works instead
VIRTUAL_ONE_PROCESS = (
    "python-can's virtual interface carries frames only between buses of one process, so `exort emulate` and "
    "`exort run` in two processes never hear each other; emulate the drives in the run's own process with "
    "`exort run --backend can_motor --emulate`, or put both on a vcan interface (e.g. --deploy exo5_vcan_500hz "
    "after `ip link add vcan0 type vcan && ip link set vcan0 up`; docs/deploy.md)"
)


@dataclass(frozen=True, slots=True)
class BusConfig:
    """The python-can bus: ``can.Bus(interface=..., channel=..., bitrate=...)``."""

    interface: str = "virtual"
    channel: str = "exort"
    bitrate: int = 1_000_000
    max_load: float = 0.70  # share of the bus the cyclic plan may use
    sync: Literal["master", "kernel"] = "master"  # who sends SYNC: the control loop, or the kernel's BCM


@dataclass(frozen=True, slots=True)
class Timeouts:
    """Per-step timeouts [s] of bring-up and the cyclic deadline."""

    boot: float = 2.0  # NMT reset communication → boot-up
    sdo: float = 0.3  # one SDO request → response
    nmt_start: float = 1.0  # NMT start → heartbeat OPERATIONAL
    enable_step: float = 0.25  # one CiA-402 transition (statusword must follow)
    tpdo_deadline: float = 0.6  # wait for the TPDOs after SYNC, as a fraction of the cycle period


@dataclass(frozen=True, slots=True)
class EStopConfig:
    """A CAN e-stop input: a frame with this COB-ID and payload means ESTOP."""

    cob_id: int
    payload: bytes


@dataclass(frozen=True, slots=True)
class DriveConfig:
    """One CiA-402 drive = one joint."""

    joint: str
    node_id: int
    mode: OperatingMode
    scaling: JointScaling
    eds: Path = DEFAULT_EDS
    rpdos: tuple[PdoLayout, ...] = ()
    tpdos: tuple[PdoLayout, ...] = ()
    heartbeat_ms: int = 20  # the drive's producer time (0x1017)
    heartbeat_timeout_ms: int = 60  # the master declares the drive lost after this silence
    max_torque_permille: int = 3000  # 0x6072
    quick_stop_option: int = 2  # 0x605A: slow down on the quick stop ramp, then SWITCH ON DISABLED
    abort_connection_option: int = 3  # 0x6007: quick stop when the drive loses the master
    quick_stop_deceleration: float = 20.0  # 0x6085, joint side [rad/s²]
    following_error_window: float = 0.05  # 0x6065, joint side [rad] (CSP)
    write_motor_data: bool = False  # write 0x6076/0x6075 from the scaling; else read 0x6076, which must match
    rated_torque_from_drive: bool = False  # the unit of ‰ is the drive's 0x6076 as read at bring-up
    peak_torque: float | None = None  # the joint's peak torque [N·m], checked against it then
    identity: tuple[tuple[int, int], ...] = ()  # 0x1018 (subindex, value) pairs the drive must show
    own_timeouts: tuple[tuple[str, float], ...] = ()  # this drive's boot / sdo / nmt_start / enable_step [s]
    joint_torque_sensor: bool = False  # its 0x6077 is a link-side joint torque sensor (torque_source: joint_sensor)
    profile: DriveProfile = field(default_factory=lambda: load_profile(GENERIC))  # its family's objects and rules

    @property
    def label(self) -> str:
        return f"node {self.node_id} ({self.joint})"


@dataclass(frozen=True, slots=True)
class MasterConfig:
    """The master's own node: its heartbeat, which every drive consumes (0x1016)."""

    node_id: int = 0x7F
    heartbeat_ms: int = 20
    drive_consumer_ms: int = 100  # 0x1016 time written into each drive


@dataclass(frozen=True, slots=True)
class DeployConfig:
    """A CAN deployment: bus, cycle rate, master and drives (in the robot's joint order)."""

    name: str
    bus: BusConfig
    rate_hz: float
    drives: tuple[DriveConfig, ...]
    master: MasterConfig = field(default_factory=MasterConfig)
    timeouts: Timeouts = field(default_factory=Timeouts)
    brake_command: BrakeCommand = "quick_stop"
    estop: EStopConfig | None = None
    source: str = ""

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def joint_names(self) -> list[str]:
        return [d.joint for d in self.drives]

    @property
    def mode(self) -> OperatingMode:
        return self.drives[0].mode

    @property
    def velocity_mapped(self) -> bool:
        """True when every drive sends its velocity in a TPDO (else the driver differentiates position)."""
        return all(any("velocity" in p.names for p in d.tpdos) for d in self.drives)

    def timeouts_of(self, drive: DriveConfig) -> Timeouts:
        """The bring-up timeouts of ``drive``: the deploy's, with the drive's own (``own_timeouts``) in place."""
        return replace(self.timeouts, **dict(drive.own_timeouts)) if drive.own_timeouts else self.timeouts

    def replace_bus(self, **changes: object) -> DeployConfig:
        """A copy with some bus fields changed (e.g. the channel for a test)."""
        import dataclasses

        return dataclasses.replace(self, bus=dataclasses.replace(self.bus, **changes))  # type: ignore[arg-type]


COMPACT_TPDO = ("statusword", "position", "torque")
COMPACT_RPDO = ("controlword", "target")
FULL_TPDOS = (("statusword", "position"), ("velocity", "torque"))


def pdo_layouts(
    node_id: int,
    mode: OperatingMode,
    rpdos: Sequence[Sequence[str]],
    tpdos: Sequence[Sequence[str]],
    rpdo_event_driven: bool = False,
) -> tuple[tuple[PdoLayout, ...], tuple[PdoLayout, ...]]:
    """RPDO and TPDO layouts at the predefined COB-IDs; ``"target"`` becomes the mode's target object.

    Raises:
        ValueError: an unknown object, more than 4 PDOs, a PDO over 8 bytes, or a layout that misses
            the controlword/target (RPDOs) or the statusword/position (TPDOs).
    """
    if len(rpdos) > 4 or len(tpdos) > 4:
        raise ValueError("a drive has at most 4 RPDOs and 4 TPDOs")

    def names(entries: Sequence[str]) -> list[str]:
        return [TARGET_OBJECT[mode] if n == "target" else n for n in entries]

    tt = EVENT_DRIVEN if rpdo_event_driven else SYNC_EVERY
    rx = tuple(layout(rpdo_cob(node_id, k), names(p), tt) for k, p in enumerate(rpdos))
    tx = tuple(layout(tpdo_cob(node_id, k), names(p), SYNC_EVERY) for k, p in enumerate(tpdos))
    rx_names = {n for p in rx for n in p.names}
    tx_names = {n for p in tx for n in p.names}
    for needed in ("controlword", TARGET_OBJECT[mode]):
        if needed not in rx_names:
            raise ValueError(f"the RPDOs must map {needed!r} (mode {mode.name})")
    for needed in ("statusword", "position"):
        if needed not in tx_names:
            raise ValueError(f"the TPDOs must map {needed!r}")
    return rx, tx
