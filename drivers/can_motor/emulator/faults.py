"""The faults a test can inject into an emulated drive, and the EMCY each drive fault sends."""

from __future__ import annotations

import enum

from drivers.can_motor import emcy


class Fault(enum.Enum):
    """Injectable faults."""

    OVER_CURRENT = "overcurrent"
    FOLLOWING_ERROR = "following_error"
    ENCODER = "encoder"
    DROP_TPDO = "drop_tpdo"
    DELAY_TPDO = "delay_tpdo"
    SILENT = "silent"
    BUS_OFF = "bus_off"
    STO = "sto"  # the STO input open: no switch on, the power stage off, the profile's EMCY and statusword bits


FAULT_EMCY = {
    Fault.OVER_CURRENT: (emcy.CONTINUOUS_OVER_CURRENT, emcy.REG_GENERIC | emcy.REG_CURRENT),
    Fault.FOLLOWING_ERROR: (emcy.FOLLOWING_ERROR, emcy.REG_GENERIC | emcy.REG_PROFILE),
    Fault.ENCODER: (emcy.INCREMENTAL_SENSOR_FAULT, emcy.REG_GENERIC | emcy.REG_MANUFACTURER),
}
