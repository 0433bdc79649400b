"""Jerk-limited smoothing of joint targets with Ruckig (state-to-state, time-optimal, synchronised).

Every move of a therapy session goes through Ruckig with the patient's velocity, acceleration and jerk
limits, so q_d, q̇_d and q̈_d are continuous and the jerk q⃛_d is bounded (Ruckig's profiles have a
piecewise-constant jerk within ±j_max).

- ``OnlineSmoother`` is the real-time one: ``Ruckig(n, period)`` in its online mode. ``set_target``
  latches a new target (the next ``step`` computes a new trajectory from the *current* smoothed state,
  so a change of target mid-move stays smooth); ``step`` advances one control period and samples the
  trajectory. After a new target the first ``step`` costs one Ruckig calculation (tens of µs); the
  others only sample (about 1 µs plus the conversion to numpy).
- ``plan_move`` computes the same trajectory offline (``Ruckig.calculate``) for load-time validation:
  duration and exact position extrema.

Durations are discretised to whole control periods (``DurationDiscretization.Discrete``), so a move
takes an integer number of cycles and the offline plan and the online run agree on timing.

Two Ruckig features are deliberately not used: intermediate waypoints (in the community edition they
are computed by a cloud service, which fails offline and must never run in the loop: a session sequences
its waypoints as successive targets instead) and position limits (Ruckig does not enforce them; the
session loader checks the range of motion itself with the trajectories' position extrema).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from ruckig import (
    DurationDiscretization,
    InputParameter,
    OutputParameter,
    Result,
    Ruckig,
    RuckigError,
    Trajectory,
)

from exort.trajectory.reference import Reference
from hal.types import FloatArray

#: Ruckig's longest trajectory [s]: a longer one ends in its code -101 (ErrorTrajectoryDuration)
MAX_TRAJECTORY_S = 7600.0
#: Ruckig's result codes (ruckig/result.hpp) -> what they mean; the Python binding names only some of them
#: and raises ``ValueError("-101 is not a valid Result.")`` for the others
RESULT_MEANINGS: dict[int, str] = {
    -1: "Ruckig failed (an unclassified error)",
    -100: "the input is invalid (a limit or state that is not a finite number, or a zero limit)",
    -101: f"the move would take longer than Ruckig's limit of {MAX_TRAJECTORY_S:g} s",
    -102: "the target lies outside the position limits",
    -104: "a zero limit leaves the move impossible",
    -110: "Ruckig could not compute the move's duration",
    -111: "Ruckig could not synchronise the joints' moves",
}
_UNNAMED_RESULT = re.compile(r"^(-?\d+) is not a valid Result")
#: the results ``OnlineSmoother.step`` compares with every period, as module globals: a binding's enum member by
#: attribute costs about 0.1 µs, a global a tenth of that
_WORKING, _FINISHED = Result.Working, Result.Finished


def ruckig_error(exc: Exception) -> str:
    """One line saying why Ruckig refused a move: the meaning of a result code the binding cannot name, else
    the first line of Ruckig's message (the rest of which lists the whole input)."""
    text = str(exc).strip()
    unnamed = _UNNAMED_RESULT.match(text)
    if unnamed:
        code = int(unnamed.group(1))
        return RESULT_MEANINGS.get(code, f"Ruckig failed with its unknown result code {code}")
    first = text.splitlines()[0].strip() if text else ""
    return first.removesuffix(" input:").strip() or type(exc).__name__


@dataclass(frozen=True)
class Limits:
    """Per-joint kinematic limits: velocity [rad/s], acceleration [rad/s²], jerk [rad/s³], all > 0."""

    velocity: FloatArray
    acceleration: FloatArray
    jerk: FloatArray

    def scaled(self, speed: float) -> Limits:
        """The limits of the same motion played ``speed`` times faster: v·s, a·s², j·s³ (0 < s ≤ 1 slows)."""
        return Limits(self.velocity * speed, self.acceleration * speed**2, self.jerk * speed**3)


@dataclass(frozen=True)
class MoveCheck:
    """An offline plan of one move: duration [s], per-joint extrema [rad] and per-joint minimum
    durations [s] (how long each joint alone would need under its limits)."""

    duration: float
    q_min: FloatArray
    q_max: FloatArray
    joint_durations: FloatArray
    trajectory: Trajectory


def _input(
    n: int, q: FloatArray, dq: FloatArray, ddq: FloatArray, target: FloatArray, limits: Limits, min_duration: float
) -> InputParameter:
    inp = InputParameter(n)
    inp.current_position = q.tolist()
    inp.current_velocity = dq.tolist()
    inp.current_acceleration = ddq.tolist()
    inp.target_position = np.asarray(target, dtype=float).tolist()
    inp.target_velocity = [0.0] * n
    inp.target_acceleration = [0.0] * n
    inp.max_velocity = limits.velocity.tolist()
    inp.max_acceleration = limits.acceleration.tolist()
    inp.max_jerk = limits.jerk.tolist()
    inp.duration_discretization = DurationDiscretization.Discrete
    if min_duration > 0:
        inp.minimum_duration = float(min_duration)
    return inp


def plan_move(
    q: FloatArray,
    dq: FloatArray,
    ddq: FloatArray,
    target: FloatArray,
    limits: Limits,
    *,
    period: float,
    min_duration: float = 0.0,
) -> MoveCheck:
    """Plan the move from (q, q̇, q̈) to rest at ``target`` offline, as ``OnlineSmoother`` will run it.

    Raises:
        ValueError: Ruckig refused the input (one line: ``ruckig_error``).
    """
    n = len(q)
    inp = _input(n, q, dq, ddq, target, limits, min_duration)
    otg = Ruckig(n, period)
    traj = Trajectory(n)
    try:
        result = otg.calculate(inp, traj)
    except (RuckigError, ValueError) as exc:  # ValueError: a result code the binding has no name for
        raise ValueError(ruckig_error(exc)) from None
    if result not in (Result.Working, Result.Finished):
        raise ValueError(f"Ruckig could not plan the move: {result}")
    ext = traj.position_extrema
    return MoveCheck(
        duration=float(traj.duration),
        q_min=np.array([e.min for e in ext]),
        q_max=np.array([e.max for e in ext]),
        joint_durations=np.array(traj.independent_min_durations, dtype=float),
        trajectory=traj,
    )


class OnlineSmoother:
    """Ruckig in online mode, one ``step`` per control period. Real-time safe after ``reset``.

    Args:
        n: number of joints.
        period: the control period [s].
    """

    def __init__(self, n: int, period: float) -> None:
        self.n = n
        self.period = period
        self._otg = Ruckig(n, period)
        self._inp = InputParameter(n)
        self._out = OutputParameter(n)
        self._inp.duration_discretization = DurationDiscretization.Discrete
        self._inp.target_velocity = [0.0] * n
        self._inp.target_acceleration = [0.0] * n
        self.ref = Reference.hold(np.zeros(n))
        self.finished = True
        self.error = ""

    def reset(self, q: FloatArray, dq: FloatArray, ddq: FloatArray | None = None) -> Reference:
        """Start from the state (q, q̇, q̈), at rest on it until a target is set."""
        z = np.zeros(self.n)
        ddq = z if ddq is None else ddq
        inp = self._inp
        inp.current_position = np.asarray(q, dtype=float).tolist()
        inp.current_velocity = np.asarray(dq, dtype=float).tolist()
        inp.current_acceleration = np.asarray(ddq, dtype=float).tolist()
        self.ref = Reference(np.array(q, dtype=float), np.array(dq, dtype=float), np.array(ddq, dtype=float), z)
        self.finished = True
        return self.ref

    def set_target(self, target: FloatArray, limits: Limits, min_duration: float = 0.0) -> None:
        """Aim at rest at ``target`` [rad] with ``limits``, taking at least ``min_duration`` [s].

        The new trajectory starts from the current smoothed state at the next ``step``.
        """
        inp = self._inp
        inp.target_position = target.tolist()
        inp.max_velocity = limits.velocity.tolist()
        inp.max_acceleration = limits.acceleration.tolist()
        inp.max_jerk = limits.jerk.tolist()
        inp.minimum_duration = float(min_duration) if min_duration > 0 else None
        self.finished = False

    def step(self) -> Reference:
        """Advance one period along the trajectory and return the new reference.

        Once the target is reached, ``finished`` is True and the reference rests on the target. A
        Ruckig error (which validated inputs should not produce) also ends the move: the reference holds
        the last position at rest and ``error`` keeps Ruckig's message. Never raises.
        """
        if self.finished:
            return self.ref
        out = self._out
        try:
            result = self._otg.update(self._inp, out)
        except (RuckigError, ValueError) as exc:  # ValueError: a result code the binding cannot name
            result = Result.Error
            self.error = ruckig_error(exc)
        if result == _WORKING:
            self.ref = Reference(
                np.array(out.new_position), np.array(out.new_velocity),
                np.array(out.new_acceleration), np.array(out.new_jerk),
            )
            out.pass_to_input(self._inp)
            return self.ref
        if result == _FINISHED:  # at rest on the target from now on
            # exactly on it: Ruckig ends within its position precision (~1e-8 rad) of the target, and the
            # next move must start from where the reference really rests
            target = list(self._inp.target_position)
            self.ref = Reference.hold(np.array(target))
            out.pass_to_input(self._inp)
            self._inp.current_position = target
        else:  # an error: hold the last position at rest
            self.error = self.error or str(result)
            self.reset(self.ref.q, np.zeros(self.n))
        self.finished = True
        return self.ref

    @property
    def remaining_s(self) -> float:
        """Time left in the current move [s] (0 when finished)."""
        if self.finished:
            return 0.0
        return max(0.0, float(self._out.trajectory.duration) - float(self._out.time))
