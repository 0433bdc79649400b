"""Run totals of the control loop (RMS and peak tracking error, peak torque), folded from the telemetry ring.

``RingTotals`` adds the rows the loop pushed into its ring to a ``RunTotals`` in batches: every
``FOLD_ROWS`` cycles (a few (FOLD_ROWS, n) temporaries, once per batch) and whenever the totals are read,
never row by row in the cycle. Tracking error statistics count CONTROL cycles only; torque peaks count every
cycle. Units: rad, N·m.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from exort.telemetry.ring import ACTIONS, Ring
from hal.types import FloatArray

#: cycles between two folds of the telemetry rows into the run totals
FOLD_ROWS = 256

_CONTROL_CODE = float(ACTIONS.index("control"))  # the action channel's value in CONTROL cycles


@dataclass
class RunTotals:
    """Accumulated over a run: ``sum_e2``, ``peak_e`` [rad] over CONTROL cycles, ``peak_tau`` [N·m] over all."""

    n: int
    cycles: int = 0
    control_cycles: int = 0
    sum_e2: FloatArray = field(init=False)
    peak_e: FloatArray = field(init=False)
    peak_tau: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        self.sum_e2 = np.zeros(self.n)
        self.peak_e = np.zeros(self.n)
        self.peak_tau = np.zeros(self.n)

    def add(self, control: NDArray[np.bool_], e: FloatArray, written: FloatArray) -> None:
        """Accumulate k cycles: ``control`` (k,) marks the CONTROL cycles, ``e`` (k, n) is the tracking error
        q − q_d [rad] and ``written`` (k, n) the torque written [N·m] of each cycle.

        The squares are summed cycle after cycle in order (``cumsum``, not a pairwise sum), so the totals are
        bit for bit those of adding one cycle at a time. Allocates (k, n) temporaries: not for every cycle.
        """
        k = control.shape[0]
        if k == 0:
            return
        self.cycles += k
        ec = e[control]
        if ec.shape[0]:
            self.control_cycles += ec.shape[0]
            self.sum_e2 = np.cumsum(np.vstack((self.sum_e2, ec * ec)), axis=0)[-1]
            np.maximum(self.peak_e, np.abs(ec).max(axis=0), out=self.peak_e)
        np.maximum(self.peak_tau, np.abs(written).max(axis=0), out=self.peak_tau)

    @property
    def rms_e(self) -> FloatArray:
        """RMS tracking error per joint over CONTROL cycles [rad]."""
        return np.sqrt(self.sum_e2 / max(self.control_cycles, 1))


class RingTotals:
    """The ``RunTotals`` of the rows pushed into ``ring`` (a ``loop_layout`` ring), folded in batches.

    ``pushed()`` is called by the loop after each row (real-time: a comparison, and every ``FOLD_ROWS``
    rows one ``fold``); ``totals`` folds the newest rows first (read it from the loop's thread or after
    the run).
    """

    def __init__(self, ring: Ring, n: int) -> None:
        lay = ring.layout
        self.ring = ring
        self._totals = RunTotals(n)
        self._folded = 0  # ring rows already in the totals
        self._every = min(FOLD_ROWS, ring.capacity)
        self._cols = (lay.channel("action").offset, lay.slice("q"), lay.slice("q_d"), lay.slice("tau"))

    def pushed(self) -> None:
        if self.ring.written - self._folded >= self._every:
            self.fold()

    def fold(self) -> None:
        """Add the rows pushed since the last fold (the ring holds them: at most ``FOLD_ROWS`` <= capacity)."""
        ring, (action, q, q_d, tau) = self.ring, self._cols
        cap, begin, end = ring.capacity, self._folded, ring.written
        while begin < end:  # at most two contiguous pieces (the ring wraps)
            start = begin % cap
            rows = ring.buffer[start: start + min(end - begin, cap - start)]
            self._totals.add(rows[:, action] == _CONTROL_CODE, rows[:, q] - rows[:, q_d], rows[:, tau])
            begin += rows.shape[0]
        self._folded = end

    @property
    def totals(self) -> RunTotals:
        self.fold()
        return self._totals
