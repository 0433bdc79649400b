"""Drive profiles: what one drive family has, per object, and what exort may therefore ask of it.

A profile (``drivers/can_motor/profiles/<name>.yaml``, package data, or a file beside a deploy config)
gives a family's objects that are absent or read-only, its PDO limits, whether it has heartbeats (else
node guarding only), the modes it runs, how it shows an open STO (EMCY codes, statusword bits), its
units, its quirks, and the manuals all this comes from. Bring-up applies it per object (``Rule``): an
object the drive lacks is skipped, a read-only one is read and compared, never written. A family that
exort cannot drive (fixed PDO mapping, node guarding only) is refused at load, saying what is missing
(``refusal``). Start-up only; nothing here runs in the cycle.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from functools import cache
from importlib.resources import files
from pathlib import Path

import yaml

from drivers.can_motor.objects import OperatingMode
from hal.config_section import Section
from hal.errors import ConfigError

PROFILE_DIR = Path(str(files("drivers.can_motor") / "profiles"))  # package data
GENERIC = "generic_cia402"


class Rule(enum.Enum):
    """What bring-up does with one object of a drive."""

    WRITE = "write"  # write it (SDO download)
    CHECK = "check"  # read-only on this drive: read it, and refuse a value other than the wanted one
    SKIP = "skip"  # absent on this drive: never asked for


@dataclass(frozen=True, slots=True)
class StoRule:
    """How a drive of this family shows an open STO (safe torque off) input: any of these EMCY error codes,
    or statusword bits ``statusword & mask == value`` with a non-zero mask."""

    emcy: frozenset[int] = frozenset()
    statusword_mask: int = 0
    statusword_value: int = 0

    @property
    def known(self) -> bool:
        """Whether the family names any sign of an open STO (else an open STO shows only as an enable timeout)."""
        return bool(self.emcy) or bool(self.statusword_mask)

    def open_in(self, statusword: int, emcy_code: int) -> bool:
        """Whether the statusword or the drive's active EMCY code says STO is open."""
        if emcy_code and emcy_code in self.emcy:
            return True
        return bool(self.statusword_mask) and statusword & self.statusword_mask == self.statusword_value


@dataclass(frozen=True, slots=True)
class DriveProfile:
    """One drive family (see the module docstring); ``source``: the YAML file it was read from."""

    name: str
    family: str
    manuals: tuple[str, ...]
    absent: frozenset[int] = frozenset()
    read_only: frozenset[int] = frozenset()
    modes: frozenset[OperatingMode] = frozenset(OperatingMode)
    rpdos: int = 4
    tpdos: int = 4
    max_entries: int = 8
    mapping: str = "configurable"  # or "fixed"
    heartbeat: bool = True  # False: node guarding only
    sto: StoRule = field(default_factory=StoRule)
    units: tuple[tuple[str, str], ...] = ()
    quirks: tuple[str, ...] = ()
    source: str = ""

    def rule(self, index: int) -> Rule:
        """What bring-up does with object ``index`` on this family."""
        if index in self.absent:
            return Rule.SKIP
        return Rule.CHECK if index in self.read_only else Rule.WRITE

    def refusal(self, mode: OperatingMode, rpdos: int, tpdos: int, entries: int) -> str | None:
        """Why exort cannot drive this family as configured (mode, PDO counts, most entries in one PDO), or None."""
        if not self.heartbeat:
            return (f"profile {self.name}: the drive has node guarding only; exort supervises drives by heartbeat "
                    "(producer 0x1017, consumer 0x1016) and needs both")
        if self.mapping != "configurable":
            return (f"profile {self.name}: the drive's PDO mapping is fixed; exort writes its own mapping "
                    "(0x1600-0x1603, 0x1A00-0x1A03) and needs it configurable")
        if mode not in self.modes:
            return (f"profile {self.name}: mode {mode.name} is not one the drive runs "
                    f"({', '.join(m.name for m in sorted(self.modes))})")
        if rpdos > self.rpdos or tpdos > self.tpdos:
            return (f"profile {self.name}: {rpdos} RPDOs and {tpdos} TPDOs configured; the drive has "
                    f"{self.rpdos} and {self.tpdos}")
        if entries > self.max_entries:
            return f"profile {self.name}: a PDO maps {entries} objects; the drive maps at most {self.max_entries}"
        return None


def _indices(sec: Section, name: str) -> frozenset[int]:
    values = sec.take(name, list, [])
    if not all(isinstance(v, int) and 0x1000 <= v <= 0xFFFF for v in values):
        raise sec.error(name, "expected a list of object indices (0x1000-0xFFFF)")
    return frozenset(values)


def _sto(sec: Section) -> StoRule:
    rule = StoRule(emcy=frozenset(sec.take("emcy", list, [])), statusword_mask=sec.take("statusword_mask", int, 0),
                   statusword_value=sec.take("statusword_value", int, 0))
    sec.done()
    return rule


def parse_profile(data: object, file: str) -> DriveProfile:
    """A profile from its YAML mapping; a wrong key or value is a ``ConfigError`` naming the file and key."""
    sec = Section(data, file)  # type: ignore[arg-type]
    modes = sec.take("modes", list, [m.name for m in OperatingMode])
    if not modes or any(m not in OperatingMode.__members__ for m in modes):
        raise sec.error("modes", f"expected some of {', '.join(OperatingMode.__members__)}")
    pdo = sec.section("pdo", {})
    profile = DriveProfile(
        name=sec.take("name", str), family=sec.take("family", str), manuals=tuple(sec.take("manuals", list)),
        absent=_indices(sec, "absent"), read_only=_indices(sec, "read_only"),
        modes=frozenset(OperatingMode[m] for m in modes),
        rpdos=pdo.integer("rpdos", 4, lo=1, hi=512), tpdos=pdo.integer("tpdos", 4, lo=1, hi=512),
        max_entries=pdo.integer("max_entries", 8, lo=1, hi=64),
        mapping=pdo.choice("mapping", ("configurable", "fixed"), "configurable"),
        heartbeat=sec.take("heartbeat", bool, True), sto=_sto(sec.section("sto", {})),
        units=tuple((str(k), str(v)) for k, v in sec.take("units", dict, {}).items()),
        quirks=tuple(str(q) for q in sec.take("quirks", list, [])), source=file,
    )
    pdo.done()
    sec.take("vendor_id", int, 0)  # for the reader: the CiA vendor id of the family (0x1018:01)
    sec.done()
    return profile


@cache
def load_profile(name: str, beside: Path | None = None) -> DriveProfile:
    """Profile ``name``: a YAML file of that name in the folder ``beside`` (a deploy config's), else the shipped
    ``profiles/<name>.yaml``.

    Raises:
        ConfigError: no such profile, or one that does not parse.
    """
    own = None if beside is None else beside / name
    path = own if own is not None and own.is_file() else PROFILE_DIR / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in PROFILE_DIR.glob("*.yaml")))
        raise ConfigError(f"no drive profile {name!r} (shipped: {known})")
    return parse_profile(yaml.safe_load(path.read_text()), str(path))
