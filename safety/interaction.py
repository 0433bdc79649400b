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
Real-time safe: one pass over the joints' floats (for n = 5 cheaper than numpy's per-call cost); the only
allocations are the state's ``tolist`` copies and two short lists of this cycle's trips; ``Hit`` records
only on a trip.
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
        self.over = [0] * n  # cycles in a row above the limit, per joint
        self._limit = self.limit.tolist()
        self._last = [0.0] * n
        self._fresh = True
        self._caught = [False] * n
        self._no_hits: list[Hit] = []

    def reset(self) -> None:
        """Forget the streaks (the run left RUNNING)."""
        n = len(self._limit)
        self.over[:] = [0] * n
        self._caught[:] = [False] * n
        self._fresh = True

    def check(self, state: JointState) -> list[Hit]:
        """This cycle's trips (onsets), for a state whose ``tau_interaction`` is set: the joints above their
        limit for the whole window first, then the catches. A NaN torque counts as above the limit and never
        as a catch; the velocity is read only on a joint at or above ``catch_torque``."""
        tau = state.tau_interaction
        if tau is None:
            return self._no_hits
        s = self.settings
        over, last, caught, limit = self.over, self._last, self._caught, self._limit
        window, fresh = self.window_cycles, self._fresh
        dq: list[float] | None = None
        full: list[int] = []
        catches: list[tuple[int, float, float]] = []
        values = tau.tolist()
        for j, x in enumerate(values):
            a = abs(x)
            over[j] = 0 if a <= limit[j] else over[j] + 1
            if a >= s.catch_torque:
                if dq is None:
                    dq = state.dq.tolist()
                v = dq[j]
                rate = (a - abs(last[j])) / self.dt
                catch = x * v < 0.0 and abs(v) > s.catch_velocity and rate > s.catch_rate and not fresh
                if catch and not caught[j]:
                    catches.append((j, v, rate))
                caught[j] = caught[j] or catch
            else:
                caught[j] = False
            last[j] = x
            if over[j] == window:
                full.append(j)
        self._fresh = False
        if not (full or catches):
            return self._no_hits
        hits = [Hit(Cause.INTERACTION_TORQUE, j, values[j], limit[j], detail=f"for {window} cycles") for j in full]
        hits += [Hit(Cause.SPASTICITY_CATCH, j, values[j], s.catch_torque,
                     detail=f"opposing {v:.3g} rad/s, rising {rate:.3g} N·m/s") for j, v, rate in catches]
        return hits
