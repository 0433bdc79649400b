"""Therapy sessions: a named sequence of exercises, compiled into Ruckig-smoothed moves and validated.

A session file (``configs/sessions/<name>.yaml``) names a ``home`` posture over the patient's rest
posture and a list of exercises (``exort.trajectory.exercises``: point_to_point, cyclic, waypoints);
angles in ``units`` (deg or rad, default rad), times in s. The format, the compilation rules and the
checks are in ``docs/sessions.md``.

``load_session`` reads, compiles and validates a file for a patient and a control rate; each refusal is a
``ConfigError`` naming the file, the key, the exercise, the joint and the value. Its offline plan runs every
move with Ruckig exactly as the loop will (whole control periods, the same blend rule), refuses a required
duration the limits cannot meet or a move whose position extrema leave the range of motion, and gives the
session's duration. Start-up only.

``SessionReference`` runs the compiled session in the loop (a ``ReferenceSource``): ``start(q, q̇)`` begins
with a Ruckig move from wherever the arm is to the first posture; ``next(dt)`` is real-time safe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exort.config import read_yaml
from exort.paths import CONFIG_DIR, find_config
from exort.trajectory.exercises import Exercise, Step, check_posture, compile_exercise
from exort.trajectory.patient import PatientProfile, angle_scale, read_posture
from exort.trajectory.reference import Reference, ReferenceSource
from exort.trajectory.smoothing import MoveCheck, OnlineSmoother, plan_move
from hal.config_section import Section
from hal.errors import ConfigError
from hal.types import FloatArray

DEFAULT_SESSION = CONFIG_DIR / "sessions" / "shoulder_flexion.yaml"
#: upper bounds of a session (docs/sessions.md, "Bounds"); an exercise's own are in ``exercises``
MAX_EXERCISES = 100
MAX_STEPS = 20_000  # moves of the whole session: the offline plan costs about 0.25 ms each
MAX_SESSION_S = 4 * 3600.0  # planned duration [s]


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
    check_posture(sec, "home", home, patient, "the home posture")
    exercises: list[Exercise] = []
    steps: list[Step] = []
    ex_secs = sec.sections("exercises")
    if not 1 <= len(ex_secs) <= MAX_EXERCISES:
        raise sec.error("exercises", f"a session needs 1 to {MAX_EXERCISES} exercises, not {len(ex_secs)}")
    for i, ex in enumerate(ex_secs):
        exercise, ex_steps = compile_exercise(ex, i, home, patient, scale)
        exercises.append(exercise)
        steps.extend(ex_steps)
        if len(steps) > MAX_STEPS:
            raise ex.error("repetitions", f"exercise {exercise.name!r}: the session reaches {len(steps)} moves here; "
                                          f"a session has at most {MAX_STEPS}")
    sec.done()
    session = Session(name, str(p), description, patient, home, exercises, steps, 1.0 / rate_hz)
    session.step_cycles = _plan(session)
    if session.duration > MAX_SESSION_S:
        raise sec.error("exercises", f"the session would take {session.duration / 3600:.3g} h; a session takes at "
                                     f"most {MAX_SESSION_S / 3600:g} h")
    return session


def _plan(session: Session) -> list[int]:
    """Plan every step offline from the home posture at rest, as ``SessionReference`` will run it.

    Returns the cycles of each step; raises ConfigError for an unachievable duration or a move whose
    position extrema leave the range of motion.
    """
    patient = session.patient
    patient_file = Path(patient.source).name
    dt = session.period
    n = len(session.home)
    q, dq, ddq = session.home.copy(), np.zeros(n), np.zeros(n)
    cycles: list[int] = []
    for i, st in enumerate(session.steps):
        where = session.describe_step(i)
        try:
            mv = plan_move(q, dq, ddq, st.target, st.limits, period=dt, min_duration=st.min_duration)
        except ValueError as exc:
            raise ConfigError(f"{where}: cannot plan the move under the limits of patient {patient_file} (times the "
                              f"exercise's speed): {exc}", file=session.source, key=st.key) from None
        if st.required and mv.duration > st.min_duration + dt + 1e-9:
            j = int(np.argmax(mv.joint_durations))
            lim = st.limits
            raise ConfigError(
                f"{where}: joint {patient.joint_names[j]}: moving {patient.fmt(abs(st.target[j] - q[j]))} "
                f"takes at least {mv.joint_durations[j]:.3g} s within the limits of patient {patient_file} (max "
                f"velocity {patient.fmt(lim.velocity[j])}/s, acceleration {patient.fmt(lim.acceleration[j])}/s², "
                f"jerk {patient.fmt(lim.jerk[j])}/s³), but {st.min_duration:.3g} s is asked",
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
        except ValueError as exc:  # the measured state is at fault (a sensor, the backend), not the session file
            raise ConfigError(f"session {s.name!r}: cannot plan the move from the arm's measured position "
                              f"{np.array2string(q, precision=4)} rad to the first posture: {exc}") from None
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
        ref = self._tick()
        for _ in range(round(dt / self.period) - 1):  # at least one tick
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
