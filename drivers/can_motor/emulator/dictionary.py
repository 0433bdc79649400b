"""The object dictionary of one emulated CiA-402 drive: values, SDO access and the PDO configuration rules.

Values come from the shipped EDS (``canopen.import_od``) and are kept decoded in ``values``. SDO transfers
(expedited and segmented, by ``canopen.sdo.SdoServer``) call ``get_data`` / ``set_data``, which check
access, length and value ranges and give CiA 301 abort codes. PDO mapping per CiA 301: changed only while
the PDO is invalid and sub 0 is 0, entries must exist and be mappable, at most 64 bits. Everything runs
on the emulator's thread; nothing here is real-time. Given a drive profile, the dictionary takes that
family's shape: its absent objects removed, its read-only ones read-only, only its modes accepted.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import canopen
from canopen.objectdictionary import ODArray, ODRecord, ODVariable
from canopen.objectdictionary.datatypes import NUMBER_TYPES, SIGNED_TYPES
from canopen.sdo import SdoAbortedError

from drivers.can_motor import objects as ob
from drivers.can_motor.objects import OperatingMode
from drivers.can_motor.pdo import decode_mapping
from drivers.can_motor.profile import DriveProfile, StoRule

ABORT_READ_ONLY = 0x06010002
ABORT_NOT_IN_OD = 0x06020000
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_PDO_LENGTH = 0x06040042
ABORT_LENGTH = 0x06070010
ABORT_NO_SUBINDEX = 0x06090011
ABORT_VALUE_RANGE = 0x06090030
ABORT_VALUE_HIGH = 0x06090031
ABORT_DEVICE_STATE = 0x08000022

PDO_TYPE_BITS = {2: 8, 3: 16, 4: 32, 5: 8, 6: 16, 7: 32}  # dummy mapping objects 0x0002..0x0007

#: a decoded object value, as ``ODVariable.decode_raw`` gives it
ODValue = int | float | str | bytes | bytearray


@dataclass(slots=True)
class Pdo:
    """One PDO as configured: its COB-ID, validity, transmission type and entries."""

    cob_id: int
    valid: bool
    transmission_type: int
    codec: struct.Struct | None
    keys: tuple[tuple[int, int], ...]  # (index, sub) per entry; (0, 0) for a dummy entry
    rtr: bool = False  # a TPDO that answers a remote request (its COB-ID's bit 30 clear)
    event_timer: float = 0.0  # a TPDO's event timer (0x180x:05) [s]; 0: none
    inhibit_time: float = 0.0  # a TPDO's inhibit time (0x180x:03, in 100 µs) [s]; 0: none


class DriveDictionary:
    """The object dictionary of node ``node_id`` from ``eds``; the drive (a subclass) gives the statusword
    and acts on the controlword."""

    comm_changed: bool
    rpdos: list[Pdo]
    tpdos: list[Pdo]
    heartbeat_period: float
    consumer_node: int
    consumer_time: float

    def __init__(self, node_id: int, eds: Path, profile: DriveProfile | None = None) -> None:
        self.object_dictionary = canopen.import_od(str(eds), node_id)
        self.values: dict[tuple[int, int], ODValue] = {}
        self.modes = frozenset(OperatingMode) if profile is None else profile.modes
        self.sto = StoRule() if profile is None else profile.sto  # how the drive shows an open STO input
        if profile is not None:
            self._take_shape(profile)

    def _take_shape(self, profile: DriveProfile) -> None:
        """The objects of a drive of ``profile``'s family: the absent ones removed, the read-only ones read-only
        (every sub-index but 0 of a record); 0x6060 takes only the profile's modes (``write_value``)."""
        od = self.object_dictionary
        for index in profile.absent:
            if index in od:
                del od[index]
        for index in profile.read_only & set(od.keys()):
            obj = od[index]
            for var in ([obj] if isinstance(obj, ODVariable) else [v for v in obj.values() if v.subindex]):
                var.access_type = "ro"

    def statusword(self) -> int:
        raise NotImplementedError

    def on_controlword(self, controlword: int) -> None:
        raise NotImplementedError

    def _variables(self) -> list[ODVariable]:
        out: list[ODVariable] = []
        for obj in self.object_dictionary.values():
            if isinstance(obj, ODRecord | ODArray):
                out.extend(obj.values())
            else:
                out.append(obj)
        return out

    def _load_defaults(self, lo: int, hi: int) -> None:
        for var in self._variables():
            if lo <= var.index <= hi:
                default = var.default if var.default is not None else (0 if var.data_type in NUMBER_TYPES else b"")
                self.values[(var.index, var.subindex)] = default
        # the 0x1016 array's sub 0 from the EDS may be missing on a compact array: keep one entry
        self.values.setdefault((ob.CONSUMER_HEARTBEAT, 0), 1)

    def _find(self, index: int, subindex: int) -> ODVariable:
        if index not in self.object_dictionary:
            raise SdoAbortedError(ABORT_NOT_IN_OD)
        obj = self.object_dictionary[index]
        if isinstance(obj, ODVariable):
            if subindex:
                raise SdoAbortedError(ABORT_NO_SUBINDEX)
            return obj
        if subindex not in obj:
            raise SdoAbortedError(ABORT_NO_SUBINDEX)
        return obj[subindex]

    def get_data(self, index: int, subindex: int, check_readable: bool = False) -> bytes:
        """SDO upload: the encoded value. Raises ``SdoAbortedError`` with the CiA 301 abort code."""
        var = self._find(index, subindex)
        if check_readable and not var.readable:
            raise SdoAbortedError(0x06010001)
        value = self.read_value(index, subindex)
        return var.encode_raw(value)

    def set_data(self, index: int, subindex: int, data: bytes, check_writable: bool = False) -> None:
        """SDO download: check access, length and range, then apply the write's effect."""
        var = self._find(index, subindex)
        if check_writable and not var.writable:
            raise SdoAbortedError(ABORT_READ_ONLY)
        if var.data_type in NUMBER_TYPES and 8 * len(data) != len(var):
            raise SdoAbortedError(ABORT_LENGTH)
        value = var.decode_raw(bytes(data))
        self.write_value(index, subindex, value)

    def read_value(self, index: int, subindex: int) -> ODValue:
        if index == ob.STATUSWORD:
            return self.statusword()
        return self.values[(index, subindex)]

    def write_value(self, index: int, subindex: int, value: ODValue) -> None:
        """Store a value, enforcing the rules of PDO configuration and the 402 objects."""
        if ob.RPDO_COMM <= index <= ob.RPDO_COMM + 3 or ob.TPDO_COMM <= index <= ob.TPDO_COMM + 3:
            self._check_pdo_comm(index, subindex, int(value))
        elif ob.RPDO_MAP <= index <= ob.RPDO_MAP + 3 or ob.TPDO_MAP <= index <= ob.TPDO_MAP + 3:
            self._check_pdo_map(index, subindex, int(value))
        elif index == ob.MODES_OF_OPERATION and value not in self.modes:
            raise SdoAbortedError(ABORT_VALUE_RANGE)
        elif index == ob.CONTROLWORD:
            self.values[(index, 0)] = value
            self.on_controlword(int(value))
            return
        self.values[(index, subindex)] = value
        if index == ob.MODES_OF_OPERATION:
            self.values[(ob.MODES_DISPLAY, 0)] = value
        if index in (ob.CONSUMER_HEARTBEAT, ob.PRODUCER_HEARTBEAT) or 0x1400 <= index <= 0x1BFF:
            self.comm_changed = True

    def _check_pdo_comm(self, index: int, subindex: int, value: int) -> None:
        if subindex == 1:
            old = int(self.values[(index, 1)])
            was_valid, now_valid = not old & ob.PDO_INVALID, not value & ob.PDO_INVALID
            if was_valid and now_valid and (old & 0x7FF) != (value & 0x7FF):
                raise SdoAbortedError(ABORT_VALUE_RANGE)  # COB-ID change on a valid PDO
            if value & (1 << 29) or not 0 < value & 0x7FF <= 0x7FF:
                raise SdoAbortedError(ABORT_VALUE_RANGE)  # no 29-bit ids; 0 is NMT
        elif subindex == 2 and (240 < value < 252 or (index < ob.TPDO_COMM and value in (252, 253))):
            raise SdoAbortedError(ABORT_VALUE_RANGE)  # reserved; RTR-only types are a TPDO's

    def _check_pdo_map(self, index: int, subindex: int, value: int) -> None:
        comm = index - 0x200
        if not int(self.values[(comm, 1)]) & ob.PDO_INVALID:
            raise SdoAbortedError(ABORT_DEVICE_STATE)  # mapping only while the PDO is invalid
        if subindex == 0:
            if value > 8:
                raise SdoAbortedError(ABORT_VALUE_HIGH)
            total = 0
            for s in range(1, value + 1):
                total += int(self.values[(index, s)]) & 0xFF
            if total > 64:
                raise SdoAbortedError(ABORT_PDO_LENGTH)
            return
        if int(self.values[(index, 0)]) != 0:
            raise SdoAbortedError(ABORT_DEVICE_STATE)  # entries only while sub 0 is 0
        if value == 0:
            return
        m_index, m_sub, bits = value >> 16, (value >> 8) & 0xFF, value & 0xFF
        if m_index in PDO_TYPE_BITS:
            if PDO_TYPE_BITS[m_index] != bits:
                raise SdoAbortedError(ABORT_NOT_MAPPABLE)
            return
        var = self._find(m_index, m_sub)
        receive = index < ob.TPDO_MAP
        if not var.pdo_mappable or len(var) != bits or (receive and not var.writable) or (
                not receive and not var.readable):
            raise SdoAbortedError(ABORT_NOT_MAPPABLE)

    # ---- PDO tables (rebuilt when the master changed the configuration) -------------------------------
    def build_pdos(self) -> None:
        """The PDO tables from the configuration objects (after the master changed them)."""
        self.rpdos = [self._pdo(ob.RPDO_COMM + k, ob.RPDO_MAP + k) for k in range(4)]
        self.tpdos = [self._pdo(ob.TPDO_COMM + k, ob.TPDO_MAP + k) for k in range(4)]
        self.heartbeat_period = int(self.values[(ob.PRODUCER_HEARTBEAT, 0)]) / 1000.0
        word = int(self.values.get((ob.CONSUMER_HEARTBEAT, 1), 0))
        self.consumer_node = (word >> 16) & 0x7F
        self.consumer_time = (word & 0xFFFF) / 1000.0
        self.comm_changed = False

    def _pdo(self, comm: int, mapping: int) -> Pdo:
        cob = int(self.values[(comm, 1)])
        n = int(self.values[(mapping, 0)])
        fmt = "<"
        keys: list[tuple[int, int]] = []
        for s in range(1, n + 1):
            word = int(self.values[(mapping, s)])
            bits = word & 0xFF
            obj = decode_mapping(word)
            if obj is None:
                var = None if (word >> 16) in PDO_TYPE_BITS else self._find(word >> 16, (word >> 8) & 0xFF)
                signed = var is not None and var.data_type in SIGNED_TYPES
                fmt += {8: "b", 16: "h", 32: "i"}[bits] if signed else {8: "B", 16: "H", 32: "I"}[bits]
                keys.append((0, 0) if var is None else (var.index, var.subindex))
            else:
                fmt += obj.fmt
                keys.append((obj.index, obj.subindex))
        valid = not cob & ob.PDO_INVALID and n > 0
        tpdo = comm >= ob.TPDO_COMM
        timer = int(self.values.get((comm, 5), 0)) / 1000.0 if tpdo else 0.0
        inhibit = int(self.values.get((comm, 3), 0)) * 100e-6 if tpdo else 0.0
        return Pdo(cob & 0x7FF, valid, int(self.values[(comm, 2)]), struct.Struct(fmt) if n else None, tuple(keys),
                   rtr=tpdo and not cob & ob.PDO_NO_RTR, event_timer=timer, inhibit_time=inhibit)

