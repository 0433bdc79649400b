"""CANopen object-dictionary indices, COB-ID functions and protocol constants (CiA 301 and CiA 402).

Only constants and tiny helpers live here, so that the master, the emulator and the tests name the same
objects the same way.
"""

from __future__ import annotations

import enum
from typing import Final

from hal.types import CommandMode

# ---- CiA 301 communication objects ---------------------------------------------------------------
DEVICE_TYPE: Final = 0x1000  # UNSIGNED32; low 16 bits = device profile (402)
ERROR_REGISTER: Final = 0x1001
COMM_CYCLE_PERIOD: Final = 0x1006  # UNSIGNED32 µs
CONSUMER_HEARTBEAT: Final = 0x1016  # sub 1..: UNSIGNED32 = node id << 16 | time [ms]
PRODUCER_HEARTBEAT: Final = 0x1017  # UNSIGNED16 ms
IDENTITY: Final = 0x1018
RPDO_COMM: Final = 0x1400  # + k; sub 1 COB-ID (bit 31: PDO not valid), sub 2 transmission type
RPDO_MAP: Final = 0x1600  # + k; sub 0 number of entries, sub 1.. entries
TPDO_COMM: Final = 0x1800
TPDO_MAP: Final = 0x1A00
PDO_INVALID: Final = 1 << 31
PDO_NO_RTR: Final = 1 << 30  # a TPDO's COB-ID: no remote request allowed

# ---- CiA 402 drive objects ---------------------------------------------------------------------
ABORT_CONNECTION_OPTION: Final = 0x6007  # INTEGER16: 0 none, 1 fault, 2 disable voltage, 3 quick stop
ERROR_CODE: Final = 0x603F
CONTROLWORD: Final = 0x6040
STATUSWORD: Final = 0x6041
QUICK_STOP_OPTION: Final = 0x605A  # INTEGER16
SHUTDOWN_OPTION: Final = 0x605B
DISABLE_OPERATION_OPTION: Final = 0x605C
FAULT_REACTION_OPTION: Final = 0x605E
MODES_OF_OPERATION: Final = 0x6060  # INTEGER8
MODES_DISPLAY: Final = 0x6061
POSITION_ACTUAL: Final = 0x6064
FOLLOWING_ERROR_WINDOW: Final = 0x6065  # UNSIGNED32 counts
VELOCITY_ACTUAL: Final = 0x606C
TARGET_TORQUE: Final = 0x6071
MAX_TORQUE: Final = 0x6072  # UNSIGNED16 ‰ of rated torque
RATED_CURRENT: Final = 0x6075  # UNSIGNED32 mA
RATED_TORQUE: Final = 0x6076  # UNSIGNED32 mN·m
TORQUE_ACTUAL: Final = 0x6077
CURRENT_ACTUAL: Final = 0x6078
TARGET_POSITION: Final = 0x607A
QUICK_STOP_DECELERATION: Final = 0x6085  # UNSIGNED32 counts/s²
TARGET_VELOCITY: Final = 0x60FF
SUPPORTED_MODES: Final = 0x6502

PROFILE_402: Final = 402

# ---- COB-IDs (predefined connection set) ----------------------------------------------------------
NMT_COB: Final = 0x000
SYNC_COB: Final = 0x080


def emcy_cob(node: int) -> int:
    return 0x080 + node


def tpdo_cob(node: int, k: int) -> int:
    """Default COB-ID of TPDO k (0-based) of ``node``: 0x180, 0x280, 0x380, 0x480 + node."""
    return 0x180 + 0x100 * k + node


def rpdo_cob(node: int, k: int) -> int:
    """Default COB-ID of RPDO k (0-based) of ``node``: 0x200, 0x300, 0x400, 0x500 + node."""
    return 0x200 + 0x100 * k + node


def sdo_tx_cob(node: int) -> int:
    """Server → client (the drive's SDO responses)."""
    return 0x580 + node


def sdo_rx_cob(node: int) -> int:
    """Client → server (requests to the drive)."""
    return 0x600 + node


def heartbeat_cob(node: int) -> int:
    return 0x700 + node


class NmtCommand(enum.IntEnum):
    """NMT command specifiers (CiA 301 §7.2.8.3.1)."""

    START = 0x01
    STOP = 0x02
    ENTER_PRE_OPERATIONAL = 0x80
    RESET_NODE = 0x81
    RESET_COMMUNICATION = 0x82


class NmtState(enum.IntEnum):
    """NMT states as carried in heartbeats (CiA 301 §7.2.8.3.2.2)."""

    BOOT_UP = 0x00
    STOPPED = 0x04
    OPERATIONAL = 0x05
    PRE_OPERATIONAL = 0x7F


class OperatingMode(enum.IntEnum):
    """0x6060 modes of operation that exort uses: the cyclic synchronous modes."""

    CSP = 8  # cyclic synchronous position
    CSV = 9  # cyclic synchronous velocity
    CST = 10  # cyclic synchronous torque

    @property
    def command_mode(self) -> CommandMode:
        return _COMMAND_MODE[self]


_COMMAND_MODE: Final = {
    OperatingMode.CSP: CommandMode.POSITION,
    OperatingMode.CSV: CommandMode.VELOCITY,
    OperatingMode.CST: CommandMode.TORQUE,
}
