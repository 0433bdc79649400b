"""The control loop's telemetry row, written in place into the ring's next slot (``loop_layout``).

A row is filled by two calls into the slot's memory (``Ring.begin`` / ``publish``, no staging copy):
``struct.pack_into`` of the scalars and the phase times (``LOOP_SCALARS``, ``time.<phase>``: native
float64s, cheaper than numpy's conversion of Python numbers), then one ``concatenate`` of the per-joint
channels (``LOOP_JOINT_CHANNELS``, contiguous in the layout) and the controller's diagnostics, which follow
them to the end of the row. Channel order comes from ``exort.telemetry.ring``; this module only checks
that the layout keeps the blocks contiguous. Real-time: no array is allocated per row (only the slot's
view and the tuples of sources); nothing raises for a bad value (NaN is stored as NaN).
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from exort.telemetry.ring import LOOP_JOINT_CHANNELS, LOOP_SCALARS, PHASES, Ring
from hal.types import FloatArray

#: the per-joint channel names in row order
JOINT_CHANNELS = tuple(name for name, _ in LOOP_JOINT_CHANNELS)


class RowWriter:
    """Writes rows of ``ring`` (a ``loop_layout`` ring for n joints and the controller's ``diagnostics``).

    Args:
        ring: the telemetry ring.
        n: number of joints.
        diagnostics: the controller's diagnostics at start-up (key -> array): their keys and order.
    """

    def __init__(self, ring: Ring, n: int, diagnostics: Mapping[str, FloatArray]) -> None:
        lay = ring.layout
        self.ring = ring
        self._pack_head = struct.Struct(f"={len(LOOP_SCALARS) + len(PHASES)}d").pack_into
        self._ring_bytes = ring.buffer.data.cast("B")
        self._row_nbytes = lay.width * ring.buffer.itemsize
        first, last = lay.channel(JOINT_CHANNELS[0]), lay.channel(JOINT_CHANNELS[-1])
        offsets = [lay.channel(c).offset for c in JOINT_CHANNELS]
        head = [lay.channel(c).offset for c in (*(s for s, _ in LOOP_SCALARS), *(f"time.{p}" for p in PHASES))]
        if offsets != list(range(first.offset, last.offset + 1, n)) or head != list(range(first.offset)):
            raise RuntimeError("the ring's layout is not loop_layout: its channels are out of order")
        self._first_joint = first.offset
        self._joint_block = slice(first.offset, last.offset + n)
        self._diag_slices = [(k, lay.slice(f"diag.{k}")) for k in diagnostics]
        # while the controller returns the same keys in the same order (1-D arrays), one concatenate fills
        # the joint block and the diagnostics
        self._diag_keys = tuple(diagnostics)
        self._diag_fast = bool(diagnostics) and all(np.ndim(v) == 1 for v in diagnostics.values())
        width = sum(int(np.size(v)) for v in diagnostics.values())
        if diagnostics and (lay.channel(f"diag.{self._diag_keys[0]}").offset != last.offset + n
                            or lay.width != last.offset + n + width):
            raise RuntimeError("the ring's layout does not end with the controller's diagnostics")

    def write(self, block: tuple[NDArray[Any], ...], diag: Mapping[str, FloatArray] | None, *head: float) -> None:
        """Push one row: ``head`` the scalars and phase times in layout order, ``block`` the per-joint
        arrays in ``JOINT_CHANNELS`` order (one array may fill adjacent channels), ``diag`` the diagnostics
        (None: NaN, not in CONTROL)."""
        ring = self.ring
        slot = ring.begin()
        self._pack_head(self._ring_bytes, slot * self._row_nbytes, *head)
        if not self._diag_slices:
            np.concatenate(block, out=ring.buffer[slot, self._joint_block], casting="unsafe")
        elif diag is not None and self._diag_fast and tuple(diag) == self._diag_keys:
            np.concatenate((*block, *diag.values()), out=ring.buffer[slot, self._first_joint:], casting="unsafe")
        else:  # other keys, or not in CONTROL (NaN)
            row = ring.buffer[slot]
            np.concatenate(block, out=row[self._joint_block], casting="unsafe")
            for key, columns in self._diag_slices:
                value = None if diag is None else diag.get(key)
                row[columns] = value if value is not None else np.nan
        ring.publish()
