"""The interaction monitors: the person's torque on each joint, and a spasticity catch.

Both read ``JointState.tau_interaction`` [N·m] (a sensor or the loop's estimate) and run only while the
supervisor is RUNNING (a held or braked arm reads its brake or hold torque as interaction):

- ``interaction_torque``: |τ_int| above the patient profile's ``max_interaction_torque`` for ``window``
  seconds in a row (whole cycles: ⌈window / period⌉) on any joint. Its reaction comes from the safety
  config: ``yield`` (pause: decelerate and hold with the compliant hold law, which gives way to a push
  above its yield torque; the operator resumes) or a stop.
- ``spasticity_catch`` (Lance: a sudden resistance opposing the motion): on a joint moving faster than
  ``catch_velocity`` the torque opposes the motion (τ_int·q̇ < 0) with |τ_int| ≥ ``catch_torque`` and
  rising faster than ``catch_rate`` [N·m/s] over the last cycle. Its reaction is ``yield`` (pause) or a
  stop; the event log names the cause and the joint.

Trips are onsets (a joint counts again once its condition has cleared). Units: N·m, rad/s, s.
Real-time safe: a few vectorised comparisons on preallocated arrays; ``Hit`` records only on a trip.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hal.types import FloatArray, JointState
from safety.monitors import Hit
from safety.reactions import Cause


@dataclass(frozen=True, slots=True)
class InteractionSettings:
    """The interaction monitors' thresholds (see the module docstring)."""

    window: float = 0.05
    catch_velocity: float = 0.3
    catch_torque: float = 3.0
    catch_rate: float = 60.0


class InteractionMonitor:
    """The two interaction monitors for n joints with per-joint torque limits ``limit`` [N·m]."""

    def __init__(self, limit: FloatArray, settings: InteractionSettings, period_s: float) -> None:
        self.limit = np.asarray(limit, dtype=float).copy()
        n = len(self.limit)
        self.settings = settings
        self.dt = float(period_s)
        self.window_cycles = max(1, math.ceil(settings.window / self.dt - 1e-9))
        self.over = np.zeros(n, dtype=np.int64)  # cycles in a row above the limit, per joint
        self._last = np.zeros(n)
        self._fresh = True
        self._caught = np.zeros(n, dtype=bool)
        self._abs = np.zeros(n)
        self._no_hits: list[Hit] = []

    def reset(self) -> None:
        """Forget the streaks (the run left RUNNING)."""
        self.over[:] = 0
        self._caught[:] = False
        self._fresh = True

    def check(self, state: JointState) -> list[Hit]:
        """This cycle's trips (onsets), for a state whose ``tau_interaction`` is set. Real-time: while no
        joint's torque reaches ``catch_torque`` (the usual case) the catch test is skipped, since it needs it."""
        tau = state.tau_interaction
        if tau is None:
            return self._no_hits
        a = np.absolute(tau, out=self._abs)
        self.over += 1
        self.over *= ~(a <= self.limit)  # NaN counts as above
        s = self.settings
        strong = a >= s.catch_torque
        onset: FloatArray | None = None
        if strong.any():
            rate = (a - np.abs(self._last)) / self.dt
            catch = ((tau * state.dq < 0.0) & (np.abs(state.dq) > s.catch_velocity) & strong
                     & (rate > s.catch_rate) & (not self._fresh))
            onset = catch & ~self._caught
            self._caught |= catch
            self._caught &= strong  # a joint's catch clears once its torque has fallen
        else:
            self._caught.fill(False)
        self._last[:] = tau
        self._fresh = False
        full = self.over == self.window_cycles
        caught = onset is not None and bool(onset.any())
        if not (caught or full.any()):
            return self._no_hits
        hits = [Hit(Cause.INTERACTION_TORQUE, int(j), float(tau[j]), float(self.limit[j]),
                    detail=f"for {self.window_cycles} cycles")
                for j in np.flatnonzero(full)]
        if caught and onset is not None:
            hits += [Hit(Cause.SPASTICITY_CATCH, int(j), float(tau[j]), s.catch_torque,
                         detail=f"opposing {float(state.dq[j]):.3g} rad/s, rising {float(rate[j]):.3g} N·m/s")
                     for j in np.flatnonzero(onset)]
        return hits
