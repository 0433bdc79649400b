"""Process data objects: the cyclic objects, PDO layouts and their precompiled ``struct`` formats.

A ``PdoLayout`` is one PDO: a COB-ID and an ordered list of mapped objects. Its ``struct.Struct`` is
built once at start-up; the cyclic path then packs with ``pack_into`` into a preallocated buffer and
unpacks with ``unpack_from``, so a cycle allocates nothing beyond the frame objects. PDO data is
little-endian, objects packed back to back from bit 0 (CiA 301 §7.4.7.1), which for the byte-sized
objects used here is exactly ``struct``'s ``<`` packing.

Mapping entries (objects 0x1600.. and 0x1A00..) are UNSIGNED32 ``index << 16 | subindex << 8 | bits``.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Final

from drivers.can_motor.objects import OperatingMode


@dataclass(frozen=True, slots=True)
class CyclicObject:
    """An object that may be mapped into a PDO."""

    name: str
    index: int
    subindex: int
    bits: int
    fmt: str  # struct format character

    @property
    def mapping(self) -> int:
        """The mapping entry: index << 16 | subindex << 8 | length in bits."""
        return self.index << 16 | self.subindex << 8 | self.bits


#: the objects exort maps, by the name used in deploy configs
OBJECTS: Final[dict[str, CyclicObject]] = {
    o.name: o
    for o in (
        CyclicObject("controlword", 0x6040, 0, 16, "H"),
        CyclicObject("statusword", 0x6041, 0, 16, "H"),
        CyclicObject("mode_display", 0x6061, 0, 8, "b"),
        CyclicObject("position", 0x6064, 0, 32, "i"),
        CyclicObject("velocity", 0x606C, 0, 32, "i"),
        CyclicObject("torque", 0x6077, 0, 16, "h"),
        CyclicObject("current", 0x6078, 0, 16, "h"),
        CyclicObject("target_position", 0x607A, 0, 32, "i"),
        CyclicObject("target_velocity", 0x60FF, 0, 32, "i"),
        CyclicObject("target_torque", 0x6071, 0, 16, "h"),
    )
}
BY_INDEX: Final[dict[tuple[int, int], CyclicObject]] = {(o.index, o.subindex): o for o in OBJECTS.values()}

#: the target object of each operating mode ("target" in a deploy config resolves to it)
TARGET_OBJECT: Final[dict[OperatingMode, str]] = {
    OperatingMode.CST: "target_torque",
    OperatingMode.CSV: "target_velocity",
    OperatingMode.CSP: "target_position",
}

#: transmission types (0x1400/0x1800 sub 2)
SYNC_EVERY: Final = 1  # synchronous, every SYNC
EVENT_DRIVEN: Final = 0xFF


@dataclass(frozen=True, slots=True)
class PdoLayout:
    """One PDO: COB-ID, mapped objects and transmission type; ``codec`` is its precompiled struct."""

    cob_id: int
    entries: tuple[CyclicObject, ...]
    transmission_type: int = SYNC_EVERY
    codec: struct.Struct = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.entries:
            raise ValueError(f"PDO 0x{self.cob_id:03X} maps no object")
        if not 0x080 < self.cob_id <= 0x7FF:
            raise ValueError(f"PDO COB-ID 0x{self.cob_id:X} is not an 11-bit COB-ID above 0x080")
        object.__setattr__(self, "codec", struct.Struct("<" + "".join(e.fmt for e in self.entries)))
        if self.codec.size > 8:
            names = ", ".join(e.name for e in self.entries)
            raise ValueError(f"PDO 0x{self.cob_id:03X} maps {self.codec.size} bytes ({names}); a CAN frame holds 8")

    @property
    def size(self) -> int:
        """Data length [bytes]."""
        return self.codec.size

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.entries)

    def mapping_words(self) -> list[int]:
        return [e.mapping for e in self.entries]


def layout(cob_id: int, names: Sequence[str], transmission_type: int = SYNC_EVERY) -> PdoLayout:
    """A PDO layout from object names (see ``OBJECTS``); an unknown name is a ValueError naming it."""
    unknown = [n for n in names if n not in OBJECTS]
    if unknown:
        raise ValueError(f"unknown PDO object {unknown[0]!r}; known: {', '.join(OBJECTS)}")
    return PdoLayout(cob_id, tuple(OBJECTS[n] for n in names), transmission_type)


def decode_mapping(word: int) -> CyclicObject | None:
    """The object a mapping entry names, or None when exort does not know it."""
    obj = BY_INDEX.get((word >> 16, (word >> 8) & 0xFF))
    return obj if obj is not None and obj.bits == word & 0xFF else None
