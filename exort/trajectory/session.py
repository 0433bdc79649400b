"""Therapy sessions: a named sequence of exercises, compiled into Ruckig-smoothed moves and validated.

A session file (``configs/sessions/<name>.yaml``)::

    name: shoulder_flexion
    description: "..."
    units: deg                        # angles in deg or rad (default rad)
    home: {elbow_flexion: 20}         # optional; over the patient's rest posture
    exercises:
      - name: "Forward flexion to 90°"
        kind: point_to_point          # point_to_point | cyclic | waypoints
        repetitions: 6
        rest: 2.0                     # s: pause after each repetition (at its end posture)
        speed: 0.8                    # optional, 0 < speed <= 1: fraction of the patient's limits
        start: {shoulder_flexion: 0}  # optional; over home
        targets:                      # visited in order, then back to start
          - {posture: {shoulder_flexion: 90}, hold: 1.5, duration: 3.0}   # duration: optional minimum
      - name: "Elbow swing"
        kind: cyclic
        repetitions: 5                # cycles
        center: {elbow_flexion: 70}   # optional; over home
        amplitude: {elbow_flexion: 35}
        period: 4.0                   # s per cycle
      - name: "Reach to mouth"
        kind: waypoints
        repetitions: 4
        blend: 0.3                    # s: head for the next waypoint this long before arriving (0: stop)
        waypoints:                    # the first is the start; a repetition ends back on it
          - {posture: {...}}
          - {posture: {...}, hold: 1.0}

Postures name joints; unnamed joints keep the posture they are based on (home, or the exercise's start).

Compilation (``Step`` list; every exercise begins with a move to its start posture, repetition -1):

- point_to_point: start → target₁ (hold) → … → targetₖ (hold) → start (rest).
- cyclic: center → center+A (≥ T/4) → center−A (T/2) → center (≥ T/4, rest). Moves are rest to rest
  at the turning points. The swing from +A to −A must be achievable in T/2 under the limits (else the
  session is refused); the quarter moves from and to the center take at least T/4, longer if the
  limits need it (a rest-to-rest quarter is more demanding than the swing).
- waypoints: W₀ → W₁ → … → Wₖ → W₀ (rest). A waypoint with no hold is passed with ``blend``: the next
  target is set ``blend`` seconds before arrival, so the arm flows through without stopping (successive
  Ruckig targets, never Ruckig's intermediate waypoints).

Validation at load (``load_session``), each refusal a ``ConfigError`` naming the file, the key, the
exercise, the joint and the value: unknown keys and wrong types; every posture within the patient's range
of motion; ``speed`` at most 1 (the patient's limits are maxima); every required duration achievable
under the limits; and a plan of every move with Ruckig, offline, exactly as it will run (durations in
whole control periods, the same blend rule), whose *position extrema* must stay within the range of
motion (Ruckig itself ignores position limits). The plan also gives the session's duration.

``SessionReference`` runs the compiled session in the loop (a ``ReferenceSource``): ``start(q, q̇)`` begins
with a Ruckig move from wherever the arm is to the first posture; ``next(dt)`` is real-time safe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from exort.config import read_yaml
from exort.paths import CONFIG_DIR, find_config
from exort.trajectory.patient import PatientProfile, angle_scale, read_posture
from exort.trajectory.reference import Reference, ReferenceSource
from exort.trajectory.smoothing import Limits, MoveCheck, OnlineSmoother, plan_move
from hal.config_section import Section
from hal.errors import ConfigError
from hal.types import FloatArray

DEFAULT_SESSION = CONFIG_DIR / "sessions" / "shoulder_flexion.yaml"
KINDS = ("point_to_point", "cyclic", "waypoints")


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
    """An exercise's identity: name, kind, repetitions and its key in the file (``exercises[i]``)."""

    name: str
    kind: str
    repetitions: int
    key: str


@dataclass
class Session:
    """A compiled, validated session.

    Attributes:
        steps: the moves in order.
        step_cycles: planned cycles of each step (move + hold) at ``period``.
        duration: planned duration from the home posture [s] (the real start may differ).
        period: the control period the plan was made for [s].
    """

    name: str
    source: str
    description: str
    patient: PatientProfile
    home: FloatArray
    exercises: list[Exercise]
    steps: list[Step]
    period: float
    step_cycles: list[int] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return sum(self.step_cycles) * self.period

    @property
    def repetitions(self) -> int:
        return sum(e.repetitions for e in self.exercises)

    def describe_step(self, i: int) -> str:
        """``exercise 'name' (exercises[2])`` for messages."""
        ex = self.exercises[self.steps[i].exercise]
        return f"exercise {ex.name!r} ({ex.key})"


# ---- loading --------------------------------------------------------------------------------------
def load_session(path: str | Path, patient: PatientProfile, *, rate_hz: float = 1000.0) -> Session:
    """Load, compile and validate a session for ``patient`` at the control rate ``rate_hz``.

    Raises:
        ConfigError: a malformed file, unknown key, wrong type, posture outside the range of motion,
            speed above the patient's limits, an unachievable duration, or a planned move that would
            leave the range of motion. The message names the file, the key, the exercise, the joint
            and the value.
    """
    p = find_config(path, "sessions", "no such session file")
    sec = Section(read_yaml(p), str(p))
    name = sec.take("name", str, p.stem)
    description = sec.take("description", str, "")
    scale, _unit = angle_scale(sec)
    joints = patient.joint_names
    home = read_posture(sec, "home", joints, scale, patient.rest) if sec.has("home") else patient.rest.copy()
    _check_posture(sec, "home", home, patient, "the home posture")
    exercises: list[Exercise] = []
    steps: list[Step] = []
    ex_secs = sec.sections("exercises")
    if not ex_secs:
        raise sec.error("exercises", "a session needs at least one exercise")
    for i, ex in enumerate(ex_secs):
        exercise, ex_steps = _compile_exercise(ex, i, home, patient, scale)
        exercises.append(exercise)
        steps.extend(ex_steps)
    sec.done()
    session = Session(name, str(p), description, patient, home, exercises, steps, 1.0 / rate_hz)
    session.step_cycles = _plan(session)
    return session


def _compile_exercise(
    ex: Section, index: int, home: FloatArray, patient: PatientProfile, scale: float
) -> tuple[Exercise, list[Step]]:
    name = ex.take("name", str)
    label = f"exercise {name!r}"
    kind = ex.choice("kind", KINDS)
    reps = ex.take("repetitions", int)
    if reps < 1:
        raise ex.error("repetitions", f"{label}: must be at least 1, not {reps}")
    rest = ex.number("rest", 0.0, lo=0.0)
    speed = ex.number("speed", 1.0, lo=0.0)
    if speed > 1.0:
        raise ex.error(
            "speed",
            f"{label}: {speed:g} would exceed the patient's limits ({patient.name}: speed is a fraction "
            f"of them, at most 1)",
        )
    ex.require("speed", speed, 0.0, strict=True, what=label)
    limits = patient.limits.scaled(speed)
    joints = patient.joint_names
    steps: list[Step] = []

    def step(target: FloatArray, key: str, rep: int, **kw: Any) -> Step:
        return Step(target, limits, exercise=index, repetition=rep, key=key, **kw)

    if kind == "point_to_point":
        start = read_posture(ex, "start", joints, scale, home) if ex.has("start") else home.copy()
        _check_posture(ex, "start", start, patient, label)
        targets = []
        for t in ex.sections("targets"):
            q = read_posture(t, "posture", joints, scale, start)
            _check_posture(t, "posture", q, patient, label)
            hold = t.number("hold", 0.0, lo=0.0)
            duration = t.number("duration", 0.0, lo=0.0)
            t.done()
            targets.append((q, hold, duration, t.path))
        if not targets:
            raise ex.error("targets", f"{label}: needs at least one target")
        steps.append(step(start, ex.key("start"), -1))
        for r in range(reps):
            for q, hold, duration, key in targets:
                steps.append(step(q, key, r, hold=hold, min_duration=duration, required=duration > 0))
            steps.append(step(start, ex.key("start"), r, hold=rest, ends_repetition=True))
    elif kind == "cyclic":
        center = read_posture(ex, "center", joints, scale, home) if ex.has("center") else home.copy()
        _check_posture(ex, "center", center, patient, label)
        amp = read_posture(ex, "amplitude", joints, scale, np.zeros(len(joints)))
        if not np.any(amp != 0):
            raise ex.error("amplitude", f"{label}: give a non-zero amplitude for at least one joint")
        amp = np.abs(amp)
        period = ex.number("period", lo=0.0)
        ex.require("period", period, 0.0, strict=True, what=label)
        for sign, word in ((1.0, "center + amplitude"), (-1.0, "center - amplitude")):
            _check_posture(ex, "amplitude", center + sign * amp, patient, f"{label} ({word})")
        steps.append(step(center, ex.key("center"), -1))
        for r in range(reps):
            steps.append(step(center + amp, ex.key("period"), r, min_duration=period / 4))
            steps.append(step(center - amp, ex.key("period"), r, min_duration=period / 2, required=True))
            steps.append(step(center, ex.key("period"), r, min_duration=period / 4, hold=rest, ends_repetition=True))
    else:  # waypoints
        blend = ex.number("blend", 0.3, lo=0.0)
        wps = []
        base = home
        for w in ex.sections("waypoints"):
            q = read_posture(w, "posture", joints, scale, base)
            _check_posture(w, "posture", q, patient, label)
            base = q
            hold = w.number("hold", 0.0, lo=0.0)
            w.done()
            wps.append((q, hold, w.path))
        if len(wps) < 2:
            raise ex.error("waypoints", f"{label}: needs at least two waypoints (a start and a goal)")
        w0 = wps[0][0]
        steps.append(step(w0, wps[0][2], -1, hold=wps[0][1]))
        for r in range(reps):
            for q, hold, key in wps[1:]:
                steps.append(step(q, key, r, hold=hold, blend=blend if hold == 0 else 0.0))
            steps.append(step(w0, wps[0][2], r, hold=rest, ends_repetition=True))
    ex.done()
    return Exercise(name, kind, reps, ex.path), steps


def _check_posture(sec: Section, key: str, q: FloatArray, patient: PatientProfile, what: str) -> None:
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


def _plan(session: Session) -> list[int]:
    """Plan every step offline from the home posture at rest, as ``SessionReference`` will run it.

    Returns the cycles of each step; raises ConfigError for an unachievable duration or a move whose
    position extrema leave the range of motion.
    """
    patient = session.patient
    dt = session.period
    n = len(session.home)
    q, dq, ddq = session.home.copy(), np.zeros(n), np.zeros(n)
    cycles: list[int] = []
    for i, st in enumerate(session.steps):
        where = session.describe_step(i)
        try:
            mv = plan_move(q, dq, ddq, st.target, st.limits, period=dt, min_duration=st.min_duration)
        except ValueError as exc:
            raise ConfigError(f"{where}: cannot plan the move: {exc}", file=session.source, key=st.key) from None
        if st.required and mv.duration > st.min_duration + dt + 1e-9:
            j = int(np.argmax(mv.joint_durations))
            raise ConfigError(
                f"{where}: joint {patient.joint_names[j]}: moving {patient.fmt(abs(st.target[j] - q[j]))} "
                f"takes at least {mv.joint_durations[j]:.3g} s within the patient's limits "
                f"(max velocity {patient.fmt(st.limits.velocity[j])}/s), but {st.min_duration:.3g} s is asked",
                file=session.source, key=st.key,
            )
        lo_bad = mv.q_min < patient.range_of_motion[:, 0] - 1e-9
        hi_bad = mv.q_max > patient.range_of_motion[:, 1] + 1e-9
        if lo_bad.any() or hi_bad.any():
            j = int(np.flatnonzero(lo_bad | hi_bad)[0])
            value = mv.q_min[j] if lo_bad[j] else mv.q_max[j]
            lo, hi = patient.range_of_motion[j]
            raise ConfigError(
                f"{where}: joint {patient.joint_names[j]}: the smoothed move reaches {patient.fmt(value)}, "
                f"outside the patient's range of motion [{patient.fmt(lo)}, {patient.fmt(hi)}]",
                file=session.source, key=st.key,
            )
        k, (q, dq, ddq) = _step_cycles(mv, st, dt, blends=i + 1 < len(session.steps))
        cycles.append(k)
    return cycles


def _step_cycles(mv: MoveCheck, st: Step, dt: float, *, blends: bool) -> tuple[int, tuple[FloatArray, ...]]:
    """The cycles ``SessionReference`` spends on step ``st`` whose move is ``mv`` (planned at period ``dt``
    [s]), and the state (q, q̇, q̈) it hands to the next step. ``blends``: a next step exists to blend into.

    A step ending at rest takes its move, one cycle that reports the finish, and its hold; a blended step
    switches at the first sample k with duration - k·dt <= blend. Start-up only.
    """
    n = len(st.target)
    move_cycles = round(mv.duration / dt)
    if st.blend > 0 and st.hold == 0 and blends and move_cycles >= 1:
        k = min(move_cycles, max(1, math.ceil((mv.duration - st.blend) / dt - 1e-9)))
        pos, vel, acc = mv.trajectory.at_time(k * dt)
        return k, (np.array(pos), np.array(vel), np.array(acc))
    return move_cycles + 1 + round(st.hold / dt), (st.target.copy(), np.zeros(n), np.zeros(n))


# ---- running --------------------------------------------------------------------------------------
class SessionReference(ReferenceSource):
    """Runs a compiled ``Session`` in the loop; a ``ReferenceSource``.

    Attributes (read by the loop for telemetry and the live display):
        exercise: current exercise index; repetition: index within it (-1 while moving to its start);
        segment: current step index; repetitions_done: repetitions completed so far;
        done: True once the last step and its pause are over (the reference then rests there).
    """

    def __init__(self, session: Session) -> None:
        self.session = session
        self.period = session.period
        self._smoother = OnlineSmoother(len(session.home), session.period)
        self._steps = session.steps
        self._hold_cycles = [round(s.hold / session.period) for s in session.steps]
        self._later_cycles = [*np.cumsum(session.step_cycles[::-1])[::-1].tolist()[1:], 0]
        self.segment = 0
        self.exercise = 0
        self.repetition = -1
        self.repetitions_done = 0
        self.elapsed = 0.0
        self._holding = 0
        self._left = 0  # planned cycles left in the current step (move and hold)
        self._done = False

    @property
    def done(self) -> bool:
        return self._done

    @property
    def progress(self) -> tuple[int, int, int]:
        """(exercise, repetition, segment), as in the class docstring."""
        return (self.exercise, self.repetition, self.segment)

    @property
    def motion_limits(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The patient's velocity, acceleration and jerk limits."""
        lim = self.session.patient.limits
        return (lim.velocity, lim.acceleration, lim.jerk)

    @property
    def remaining_s(self) -> float:
        """Planned time left [s]: the current step's move and pause (counted down from its plan, made when
        the step began) plus every later step."""
        if self._done:
            return 0.0
        return (self._left + self._later_cycles[self.segment]) * self.period

    def start(self, q: FloatArray, dq: FloatArray) -> Reference:
        """Begin at the measured state with a Ruckig move to the first posture (the measured velocity
        clipped to the limits).

        Raises:
            ConfigError: that approach would go further outside the range of motion than the arm already
                is (only possible when it starts moving fast).
        """
        s = self.session
        st = self._steps[0]
        patient = s.patient
        q = np.asarray(q, dtype=float)
        # a measured velocity beyond the limits (a first velocity estimate can be garbage) is not adopted
        dq = np.clip(np.nan_to_num(np.asarray(dq, dtype=float)), -st.limits.velocity, st.limits.velocity)
        try:
            mv = plan_move(q, dq, np.zeros(len(q)), st.target, st.limits, period=self.period)
        except ValueError as exc:
            raise ConfigError(f"cannot plan the move from the arm's position to the first posture: {exc}",
                              file=s.source) from None
        lo = np.minimum(patient.range_of_motion[:, 0], q) - 1e-6
        hi = np.maximum(patient.range_of_motion[:, 1], q) + 1e-6
        bad = np.flatnonzero((mv.q_min < lo) | (mv.q_max > hi))
        if bad.size:
            j = int(bad[0])
            raise ConfigError(
                f"the move from the arm's position to the first posture would reach "
                f"{patient.fmt(float(mv.q_min[j] if mv.q_min[j] < lo[j] else mv.q_max[j]))} at joint "
                f"{patient.joint_names[j]}, outside the range of motion",
                file=s.source,
            )
        self.segment, self.exercise, self.repetition = 0, st.exercise, st.repetition
        self.repetitions_done, self.elapsed, self._holding, self._done = 0, 0.0, 0, False
        self._left = _step_cycles(mv, st, self.period, blends=len(self._steps) > 1)[0]
        ref = self._smoother.reset(q, dq)
        self._smoother.set_target(st.target, st.limits, st.min_duration)
        return ref

    def next(self, dt: float) -> Reference:
        """Advance ``dt`` [s] (whole control periods) and return the reference. Real-time safe."""
        ref = self._smoother.ref
        for _ in range(max(1, round(dt / self.period))):
            ref = self._tick()
        self.elapsed += dt
        return ref

    def _tick(self) -> Reference:
        sm = self._smoother
        if self._done:
            return sm.step()
        if self._left > 0:
            self._left -= 1
        if self._holding > 0:
            self._holding -= 1
            if self._holding == 0:
                self._advance()
            return sm.ref
        ref = sm.step()
        st = self._steps[self.segment]
        if sm.finished:
            self._holding = self._hold_cycles[self.segment]
            if self._holding == 0:
                self._advance()
        elif st.blend > 0 and st.hold == 0 and self.segment + 1 < len(self._steps) and (
            sm.remaining_s <= st.blend + 1e-9
        ):
            self._advance()
        return ref

    def _advance(self) -> None:
        """Leave the current step for the next one (or finish)."""
        if self._steps[self.segment].ends_repetition:
            self.repetitions_done += 1
        if self.segment + 1 >= len(self._steps):
            self._done = True
            return
        self.segment += 1
        self._left = self.session.step_cycles[self.segment]
        st = self._steps[self.segment]
        self.exercise, self.repetition = st.exercise, st.repetition
        self._smoother.set_target(st.target, st.limits, st.min_duration)
