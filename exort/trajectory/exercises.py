"""Exercises: one ``exercises[i]`` section of a session file compiled into a list of ``Step`` moves.

Three kinds (the file format and the compilation rules are in ``docs/sessions.md``):
``point_to_point`` (start → targets → start), ``cyclic`` (center ± amplitude, one period per repetition)
and ``waypoints`` (W₀ → … → Wₖ → W₀, blended through waypoints without a hold). Every exercise begins with
a move to its start posture (repetition -1). Angles are rad after reading (``units`` of the file scaled by
``scale``), durations s. Every posture is checked against the patient's range of motion here; whether the
moves are achievable is ``exort.trajectory.session``'s offline plan. Start-up only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from exort.interaction.mode_config import ModeSpec, read_mode
from exort.trajectory.patient import PatientProfile, read_posture
from exort.trajectory.smoothing import Limits
from hal.config_section import Section
from hal.types import FloatArray

#: upper bounds of an exercise's numbers, far above any therapy session (docs/sessions.md, "Bounds")
MAX_REPETITIONS = 1000
MAX_POSTURES = 100  # targets of a point_to_point, waypoints of a waypoints exercise
MAX_TIME_S = 600.0  # a hold, rest, duration or cyclic period [s]
MAX_BLEND_S = 10.0  # a waypoints exercise's blend [s]


@dataclass(frozen=True)
class Step:
    """One smoothed move to rest at ``target`` [rad], then ``hold`` [s] standing there.

    Attributes:
        min_duration: the move takes at least this long [s] (0: time-optimal under ``limits``).
        required: True when ``min_duration`` is a requirement of the session (a cyclic period or an
            explicit duration) that the limits must allow, rather than a lower bound.
        blend: switch to the next step this long before arriving [s] (0: arrive at rest); only with
            ``hold`` = 0.
        exercise: index of the exercise; repetition: index within it (-1 for the move to its start).
        ends_repetition: completing this step completes a repetition.
        key: where the step comes from in the file (for messages).
    """

    target: FloatArray
    limits: Limits
    min_duration: float = 0.0
    required: bool = False
    hold: float = 0.0
    blend: float = 0.0
    exercise: int = 0
    repetition: int = -1
    ends_repetition: bool = False
    key: str = ""


@dataclass(frozen=True)
class Exercise:
    """An exercise's identity: name, kind, repetitions, its key in the file (``exercises[i]``) and its
    interaction mode (``exort.interaction.mode_config``)."""

    name: str
    kind: str
    repetitions: int
    key: str
    mode: ModeSpec = field(default_factory=ModeSpec)


def check_posture(sec: Section, key: str, q: FloatArray, patient: PatientProfile, what: str) -> None:
    """Refuse a posture outside the patient's range of motion, naming the joint and the value."""
    bad = patient.outside(q)
    if bad < 0:
        return
    jn = patient.joint_names[bad]
    lo, hi = patient.range_of_motion[bad]
    raise sec.error(
        f"{key}.{jn}" if key != "amplitude" else key,
        f"{what}: joint {jn}: {patient.fmt(q[bad])} is outside the patient's range of motion "
        f"[{patient.fmt(lo)}, {patient.fmt(hi)}] ({Path(patient.source).name})",
    )


@dataclass(frozen=True)
class _Frame:
    """What every kind's compiler shares: the exercise's label and settings, and how postures are read."""

    label: str
    index: int
    repetitions: int
    rest: float
    limits: Limits
    home: FloatArray
    patient: PatientProfile
    scale: float

    def step(self, target: FloatArray, key: str, rep: int, **kw: Any) -> Step:
        return Step(target, self.limits, exercise=self.index, repetition=rep, key=key, **kw)

    def posture(self, sec: Section, key: str, base: FloatArray, *, optional: bool = False) -> FloatArray:
        """The posture ``key`` of ``sec`` over ``base`` (``base`` itself if ``optional`` and absent), checked
        against the range of motion."""
        if optional and not sec.has(key):
            q = base.copy()
        else:
            q = read_posture(sec, key, self.patient.joint_names, self.scale, base)
        check_posture(sec, key, q, self.patient, self.label)
        return q


def _point_to_point_steps(ex: Section, f: _Frame) -> list[Step]:
    """start → target₁ (hold) → … → targetₖ (hold) → start (rest), per repetition."""
    start = f.posture(ex, "start", f.home, optional=True)
    targets = []
    for t in _postures(ex, "targets"):
        q = f.posture(t, "posture", start)
        hold = t.number("hold", 0.0, lo=0.0, hi=MAX_TIME_S)
        duration = t.number("duration", 0.0, lo=0.0, hi=MAX_TIME_S)
        t.done()
        targets.append((q, hold, duration, t.path))
    if not targets:
        raise ex.error("targets", f"{f.label}: needs at least one target")
    steps = [f.step(start, ex.key("start"), -1)]
    for r in range(f.repetitions):
        for q, hold, duration, key in targets:
            steps.append(f.step(q, key, r, hold=hold, min_duration=duration, required=duration > 0))
        steps.append(f.step(start, ex.key("start"), r, hold=f.rest, ends_repetition=True))
    return steps


def _cyclic_steps(ex: Section, f: _Frame) -> list[Step]:
    """center → center+A (≥ T/4) → center−A (T/2, required) → center (≥ T/4, rest), per repetition."""
    center = f.posture(ex, "center", f.home, optional=True)
    amp = read_posture(ex, "amplitude", f.patient.joint_names, f.scale, np.zeros(len(f.home)))
    if not np.any(amp != 0):
        raise ex.error("amplitude", f"{f.label}: give a non-zero amplitude for at least one joint")
    amp = np.abs(amp)
    period = ex.number("period", lo=0.0, hi=MAX_TIME_S)
    ex.require("period", period, 0.0, strict=True, what=f.label)
    for sign, word in ((1.0, "center + amplitude"), (-1.0, "center - amplitude")):
        check_posture(ex, "amplitude", center + sign * amp, f.patient, f"{f.label} ({word})")
    key = ex.key("period")
    steps = [f.step(center, ex.key("center"), -1)]
    for r in range(f.repetitions):
        steps.append(f.step(center + amp, key, r, min_duration=period / 4))
        steps.append(f.step(center - amp, key, r, min_duration=period / 2, required=True))
        steps.append(f.step(center, key, r, min_duration=period / 4, hold=f.rest, ends_repetition=True))
    return steps


def _waypoint_steps(ex: Section, f: _Frame) -> list[Step]:
    """W₀ → W₁ → … → Wₖ → W₀ (rest), per repetition; a waypoint without a hold is passed with ``blend``."""
    blend = ex.number("blend", 0.3, lo=0.0, hi=MAX_BLEND_S)
    wps = []
    base = f.home
    for w in _postures(ex, "waypoints"):
        q = f.posture(w, "posture", base)
        base = q
        hold = w.number("hold", 0.0, lo=0.0, hi=MAX_TIME_S)
        w.done()
        wps.append((q, hold, w.path))
    if len(wps) < 2:
        raise ex.error("waypoints", f"{f.label}: needs at least two waypoints (a start and a goal)")
    w0, hold0, key0 = wps[0]
    steps = [f.step(w0, key0, -1, hold=hold0)]
    for r in range(f.repetitions):
        for q, hold, key in wps[1:]:
            steps.append(f.step(q, key, r, hold=hold, blend=blend if hold == 0 else 0.0))
        steps.append(f.step(w0, key0, r, hold=f.rest, ends_repetition=True))
    return steps


def _postures(ex: Section, key: str) -> list[Section]:
    """The list ``key`` of ``ex``, at most ``MAX_POSTURES`` long."""
    items = ex.sections(key)
    if len(items) > MAX_POSTURES:
        raise ex.error(key, f"{len(items)} entries; an exercise has at most {MAX_POSTURES}")
    return items


#: exercise kind -> its compiler
_COMPILERS: dict[str, Callable[[Section, _Frame], list[Step]]] = {
    "point_to_point": _point_to_point_steps,
    "cyclic": _cyclic_steps,
    "waypoints": _waypoint_steps,
}
KINDS = tuple(_COMPILERS)


def _speed_limits(ex: Section, patient: PatientProfile, label: str) -> Limits:
    """The patient's limits scaled by the exercise's ``speed`` (0 < speed <= 1: they are maxima)."""
    speed = ex.number("speed", 1.0, lo=0.0)
    if speed > 1.0:
        raise ex.error(
            "speed",
            f"{label}: {speed:g} would exceed the patient's limits ({patient.name}: speed is a fraction "
            f"of them, at most 1)",
        )
    ex.require("speed", speed, 0.0, strict=True, what=label)
    return patient.limits.scaled(speed)


def compile_exercise(
    ex: Section, index: int, home: FloatArray, patient: PatientProfile, scale: float
) -> tuple[Exercise, list[Step]]:
    """The exercise of section ``ex`` (``exercises[index]``) and its steps; postures over ``home`` [rad],
    file angles times ``scale`` give rad.

    Raises:
        ConfigError: an unknown key, a wrong type or value, or a posture outside the range of motion.
    """
    name = ex.take("name", str)
    label = f"exercise {name!r}"
    kind = ex.choice("kind", KINDS)
    reps = ex.take("repetitions", int)
    if not 1 <= reps <= MAX_REPETITIONS:
        raise ex.error("repetitions", f"{label}: must be from 1 to {MAX_REPETITIONS}, not {reps}")
    rest = ex.number("rest", 0.0, lo=0.0, hi=MAX_TIME_S)
    limits = _speed_limits(ex, patient, label)
    frame = _Frame(label, index, reps, rest, limits, home, patient, scale)
    steps = _COMPILERS[kind](ex, frame)
    mode = read_mode(ex, len(home), scale, label)
    ex.done()
    return Exercise(name, kind, reps, ex.path, mode), steps
