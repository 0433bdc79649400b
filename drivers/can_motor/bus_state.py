"""The CAN controller's error state, from SocketCAN error frames and failed sends.

SocketCAN reports controller events as error frames (``linux/can/error.h``): the error class is in the
CAN id (``CAN_ERR_CRTL`` 0x004, ``CAN_ERR_BUSOFF`` 0x040, ``CAN_ERR_RESTARTED`` 0x100, ...) and for
``CAN_ERR_CRTL`` byte 1 says which counter crossed which limit (warning at 96, passive at 128). python-can
delivers them as ``Message(is_error_frame=True)`` with the class bits in ``arbitration_id``. A send that
raises (``ENOBUFS``/``ENETDOWN`` on a bus-off controller) counts as well, and a receive that raises (the
interface down, ``ip link set can0 down``, or gone, an adapter unplugged) is bus-off at once.

A bus-off that the controller reported (``CAN_ERR_BUSOFF``) or that a failed receive implies ends only when
the controller reports a restart (``CAN_ERR_RESTARTED``, or ``CAN_ERR_CRTL`` back to active), which an
interface that was down and came back up need not send (nor a ``vcan``): the session is then restarted. A
bus-off inferred from failed sends alone (``SEND_FAILURES_BUS_OFF`` in a row: a full transmit queue,
``ENOBUFS``, during a burst or while a cable is out) ends at the next received frame that proves the
controller is on the bus again (``on_frames_received``: the master calls it for a fresh TPDO, which the drives
send in answer to its SYNC), back to the state before it; a send that succeeds does not end it (the kernel
queues frames even while the controller is bus-off). Real-time safe: integer tests.
"""

from __future__ import annotations

import enum
from typing import Final

CAN_ERR_TX_TIMEOUT: Final = 0x001
CAN_ERR_LOSTARB: Final = 0x002
CAN_ERR_CRTL: Final = 0x004
CAN_ERR_PROT: Final = 0x008
CAN_ERR_TRX: Final = 0x010
CAN_ERR_ACK: Final = 0x020
CAN_ERR_BUSOFF: Final = 0x040
CAN_ERR_BUSERROR: Final = 0x080
CAN_ERR_RESTARTED: Final = 0x100

CRTL_RX_OVERFLOW: Final = 0x01
CRTL_TX_OVERFLOW: Final = 0x02
CRTL_RX_WARNING: Final = 0x04
CRTL_TX_WARNING: Final = 0x08
CRTL_RX_PASSIVE: Final = 0x10
CRTL_TX_PASSIVE: Final = 0x20
CRTL_ACTIVE: Final = 0x40

#: consecutive failed sends after which the controller is taken to be bus-off
SEND_FAILURES_BUS_OFF: Final = 3


class BusState(enum.IntEnum):
    """Error state of the local CAN controller (ISO 11898-1), ordered by severity."""

    ACTIVE = 0
    WARNING = 1  # an error counter ≥ 96
    PASSIVE = 2  # an error counter ≥ 128: the node may no longer signal errors actively
    BUS_OFF = 3  # TEC > 255: the controller has left the bus


class BusMonitor:
    """Tracks the controller state (error frames, failed sends, failed receives) and counts error frames and
    failed sends."""

    def __init__(self) -> None:
        self.state = BusState.ACTIVE
        self.error_frames = 0
        self.send_failures = 0
        self.consecutive_send_failures = 0
        self.worst = BusState.ACTIVE  # the worst state since start (for summaries)
        self.inferred_from_sends = False  # BUS_OFF only because sends failed: a received frame ends it
        self._before_inferred = BusState.ACTIVE  # the state it then goes back to

    def on_error_frame(self, can_id: int, data: bytes | bytearray) -> BusState:
        """Update from one error frame; returns the new state."""
        self.error_frames += 1
        if can_id & CAN_ERR_BUSOFF:
            self._set(BusState.BUS_OFF)
        elif can_id & CAN_ERR_RESTARTED:
            self._set(BusState.ACTIVE)
        elif can_id & CAN_ERR_CRTL and len(data) > 1:
            status = data[1]
            if status & (CRTL_RX_PASSIVE | CRTL_TX_PASSIVE):
                self._set(BusState.PASSIVE)
            elif status & (CRTL_RX_WARNING | CRTL_TX_WARNING):
                self._set(BusState.WARNING)
            elif status & CRTL_ACTIVE:
                self._set(BusState.ACTIVE)
        return self.state

    def on_send(self, ok: bool) -> None:
        """Record a send attempt; repeated failures mean bus-off."""
        if ok:
            self.consecutive_send_failures = 0
            return
        self.send_failures += 1
        self.consecutive_send_failures += 1
        if self.consecutive_send_failures >= SEND_FAILURES_BUS_OFF and self.state is not BusState.BUS_OFF:
            before = self.state
            self._set(BusState.BUS_OFF)
            self.inferred_from_sends, self._before_inferred = True, before

    def on_frames_received(self) -> bool:
        """Frames came in that prove the controller is on the bus (a fresh TPDO): a bus-off inferred from failed
        sends alone is over, back to the state before it. True when it ended one (one boolean test otherwise)."""
        if not self.inferred_from_sends:
            return False
        self._set(self._before_inferred)
        self.consecutive_send_failures = 0
        return True

    def on_receive_failed(self) -> None:
        """Record a receive that raised: the interface is down or gone, the controller off the bus (the master
        counts them, ``BusCycleStats.receive_failures``)."""
        self._set(BusState.BUS_OFF)

    def _set(self, state: BusState) -> None:
        self.state = state
        self.inferred_from_sends = False  # (on_send sets it again after an inferred bus-off)
        self.worst = max(self.worst, state)
