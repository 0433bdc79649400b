"""EMCY (emergency) frames: layout, error codes and decoding into drive-fault events.

An EMCY frame (COB-ID 0x080 + node, CiA 301 §7.2.7) has 8 bytes: error code (UNSIGNED16, little
endian), error register 0x1001 (UNSIGNED8) and 5 manufacturer-specific bytes. Error code 0x0000 is
"error reset / no error"; by the CiA 301 EMCY state machine a producer may send it when one of several
errors is repaired, with the errors that remain in the error register (transition 3), so only a reset
with the error register clear means every error is gone (transition 5). The error class text comes
from ``canopen``'s table; the specific codes that CiA 402 drives (and the emulator) send are named here.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Final

from canopen.emcy import EmcyError

EMCY_FORMAT: Final = struct.Struct("<HB5s")

# error codes (CiA 301 table 21, CiA 402 annex)
NO_ERROR: Final = 0x0000
GENERIC_ERROR: Final = 0x1000
CONTINUOUS_OVER_CURRENT: Final = 0x2310
SHORT_CIRCUIT: Final = 0x2320
DC_LINK_OVER_VOLTAGE: Final = 0x3210
MOTOR_OVER_TEMPERATURE: Final = 0x4310
INCREMENTAL_SENSOR_FAULT: Final = 0x7305
COMMUNICATION: Final = 0x8100
CAN_PASSIVE: Final = 0x8120
HEARTBEAT_ERROR: Final = 0x8130  # life guard / heartbeat error
RECOVERED_FROM_BUS_OFF: Final = 0x8140
PDO_LENGTH_ERROR: Final = 0x8210
FOLLOWING_ERROR: Final = 0x8611

SPECIFIC: Final[dict[int, str]] = {
    CONTINUOUS_OVER_CURRENT: "continuous over-current",
    SHORT_CIRCUIT: "short circuit / earth leakage",
    DC_LINK_OVER_VOLTAGE: "DC link over-voltage",
    MOTOR_OVER_TEMPERATURE: "motor over-temperature",
    INCREMENTAL_SENSOR_FAULT: "incremental sensor 1 fault (encoder)",
    COMMUNICATION: "communication",
    CAN_PASSIVE: "CAN in error passive mode",
    HEARTBEAT_ERROR: "life guard or heartbeat error (lost the master)",
    RECOVERED_FROM_BUS_OFF: "recovered from bus-off",
    PDO_LENGTH_ERROR: "PDO not processed due to length error",
    FOLLOWING_ERROR: "following error",
}

# error register bits (0x1001)
REG_GENERIC: Final = 0x01
REG_CURRENT: Final = 0x02
REG_VOLTAGE: Final = 0x04
REG_TEMPERATURE: Final = 0x08
REG_COMMUNICATION: Final = 0x10
REG_PROFILE: Final = 0x20
REG_MANUFACTURER: Final = 0x80


@dataclass(frozen=True, slots=True)
class EmcyEvent:
    """A decoded EMCY frame from one node."""

    node: int
    code: int
    register: int
    data: bytes
    timestamp: float

    @property
    def is_reset(self) -> bool:
        """True for "error reset / no error" (code 0x00xx)."""
        return self.code & 0xFF00 == 0

    @property
    def all_clear(self) -> bool:
        """True for an error reset with the error register clear: every error repaired (CiA 301 EMCY
        transition 5). A reset with register bits set repaired one error of several (transition 3)."""
        return self.is_reset and self.register == 0

    @property
    def text(self) -> str:
        """Error class and, where known, the specific error: ``Current: continuous over-current``."""
        cls = EmcyError(self.code, self.register, self.data, self.timestamp).get_desc()
        specific = SPECIFIC.get(self.code)
        return f"{cls}: {specific}" if specific and cls else (specific or cls or "unknown error code")

    def __str__(self) -> str:
        return f"node {self.node}: EMCY 0x{self.code:04X} ({self.text}), error register 0x{self.register:02X}"


def encode_emcy(code: int, register: int, data: bytes = b"") -> bytes:
    """The 8 data bytes of an EMCY frame."""
    return EMCY_FORMAT.pack(code, register, data)


def decode_emcy(node: int, data: bytes | bytearray, timestamp: float) -> EmcyEvent | None:
    """Decode an EMCY frame; None when its length is not 8 (a malformed frame, counted by the caller)."""
    if len(data) != EMCY_FORMAT.size:
        return None
    code, register, vendor = EMCY_FORMAT.unpack(data)
    return EmcyEvent(node, code, register, bytes(vendor), timestamp)
