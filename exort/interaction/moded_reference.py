"""A session's reference shaped by each exercise's interaction mode (the loop's ``reference`` step).

``ModedReference`` wraps a ``SessionReference``: the session plays as before (its timing, its progress, its
repetitions), and during an exercise's repetitions (not the move to its start, repetition -1, which is
passive so that every exercise starts from its start posture) the exercise's mode turns the session's
reference into the one the inner law tracks (``InteractionMode.shape``), from the interaction torque the
loop ``observe``s (``JointState.tau_interaction``; NaN reads as 0 in the mode). A mode starts from the last
reference the loop tracked, so the reference is continuous when a mode begins. When a mode ends, the offset between its
last reference and the session's fades out along a minimum-jerk blend over ``BLEND_S``. Each change of
session step tells the exercise's mode the path it runs (``begin_segment(start, goal)``) and cues the
simulated patient (``cue(goal, repetition)``), when one is attached.

``mode_torque`` [N·m] is the mode's own torque on the virtual arm this cycle (environment and walls;
NaN in passive), an array the mode writes once and never changes. Units: rad, rad/s, rad/s², N·m, s.
Real-time: ``observe`` keeps a reference; ``next`` makes the mode's one compiled step (the blend after a
mode is small numpy arithmetic); the modes are built at start-up.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from exort.interaction.modes import AdmittanceMode, InteractionMode
from exort.trajectory.reference import Reference, ReferenceSource
from exort.trajectory.session import SessionReference
from hal.types import FloatArray, JointState

#: how long the fade from a mode's last reference back onto the session's takes [s]
BLEND_S = 1.0

Cue = Callable[[FloatArray, int], None]


class ModedReference(ReferenceSource):
    """The session ``base`` with ``modes[i]`` for exercise i (see the module docstring)."""

    def __init__(self, base: SessionReference, modes: Sequence[InteractionMode], cue: Cue | None = None) -> None:
        self.base = base
        self.modes = list(modes)
        self.cue = cue
        n = len(base.session.home)
        self._no_torque = np.zeros(n)  # τ_int before the loop observes one
        self._observed = self._no_torque  # this cycle's state.tau_interaction (NaN reads as 0 in a mode)
        self._nan = np.full(n, np.nan)
        self._mode_torque = self._nan  # the active mode's torque array of this cycle, never written here
        self._active: InteractionMode | None = None
        self._key = (-1, -1)
        self._segment = -1
        self._last = Reference.hold(base.session.home)
        self._offset = np.zeros(n)
        self._blend_left = 0.0
        self._ended = False  # the session's last repetition has been ended (``end_repetition``)

    @property
    def done(self) -> bool:
        return self.base.done

    @property
    def progress(self) -> tuple[int, int, int]:
        return self.base.progress

    @property
    def motion_limits(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        return self.base.motion_limits

    @property
    def mode_torque(self) -> FloatArray:
        return self._mode_torque

    def start(self, q: FloatArray, dq: FloatArray) -> Reference:
        ref = self.base.start(q, dq)
        self._active, self._key, self._segment, self._blend_left = None, (-1, -1), -1, 0.0
        self._ended = False
        self._mode_torque = self._nan
        self._follow(ref)
        self._last = ref
        return ref

    def observe(self, state: JointState) -> None:
        tau = state.tau_interaction
        self._observed = self._no_torque if tau is None else tau

    def next(self, dt: float) -> Reference:
        ref = self.base.next(dt)
        self._follow(ref)
        mode = self._active
        if isinstance(mode, AdmittanceMode):
            shaped = mode.shape(ref, self._observed, dt)
            self._mode_torque = mode.torque
        else:
            shaped = self._blend(ref, dt) if self._blend_left > 0.0 else ref
        self._last = shaped
        return shaped

    def _follow(self, ref: Reference) -> None:
        """Cue a new step; start, end or adapt the exercise's mode as its repetitions go by."""
        base = self.base
        if base.segment != self._segment:
            self._segment = base.segment
            st = base.session.steps[base.segment]
            self.modes[base.exercise].begin_segment(ref.q, st.target)
            if self.cue is not None:
                self.cue(st.target, st.repetition)
        key = (base.exercise, base.repetition)
        if key != self._key:
            self._switch(key, ref)
        if base.done and not self._ended:  # the session's last repetition ends with it
            self._ended = True
            if key[1] >= 0:
                self.modes[key[0]].end_repetition(key[1])

    def _switch(self, key: tuple[int, int], ref: Reference) -> None:
        """Leave the repetition ``self._key`` (its mode adapts, whichever exercise comes next) for ``key``."""
        (ex, rep), self._key = self._key, key
        if rep >= 0:
            self.modes[ex].end_repetition(rep)
        mode = self.modes[key[0]] if key[1] >= 0 else None
        if mode is self._active:
            return
        if isinstance(self._active, AdmittanceMode):  # leaving a mode: fade its offset out; no mode torque
            self._offset = self._last.q - ref.q
            self._blend_left = BLEND_S
            self._mode_torque = self._nan
        self._active = mode
        if isinstance(mode, AdmittanceMode):
            mode.reset(self._last.q, self._last)

    def _blend(self, ref: Reference, dt: float) -> Reference:
        """``ref`` plus the offset of the mode that ended, faded by a minimum-jerk weight 1 → 0."""
        self._blend_left = max(self._blend_left - dt, 0.0)
        s = 1.0 - self._blend_left / BLEND_S
        w = 1.0 - (10.0 * s**3 - 15.0 * s**4 + 6.0 * s**5)
        dw = -(30.0 * s**2 - 60.0 * s**3 + 30.0 * s**4) / BLEND_S
        ddw = -(60.0 * s - 180.0 * s**2 + 120.0 * s**3) / BLEND_S**2
        o = self._offset
        return Reference(ref.q + w * o, ref.dq + dw * o, ref.ddq + ddw * o, ref.dddq.copy())
