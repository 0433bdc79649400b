"""The pass-through supervisor: no monitors, only the actuator peak-torque clamp. For research and tests.

It implements the whole ``safety.verdict.Supervisor`` protocol, so the one control loop runs with it:

- CONTROL while running; ``limit`` clips the torque to ±torque_peak [N·m]; a missing or non-finite torque
  becomes torque off with the brakes engaged (as ``JointInterface.write`` would do anyway).
- A STOP request (``request`` from any thread, ``fire`` in the loop's) or a stored background exception
  starts its stop: the injected stop law (category 2: decelerate, hold with gravity compensation), or
  torque off with brakes without one. A requested stop ends in HOLD (SAFE_OFF when braked), a background
  fault in FAULT. ``settled`` is always True: the loop's hold time counts from the stop request.
- Research runs (``divergence_rad`` given) end as diverged in the cycle whose state is not finite, whose
  error max |q − q_d| exceeds ``divergence_rad`` [rad], or whose torque is not finite (or missing: the
  controller raised); the command of that cycle is torque off and ``ended`` is True. The reference's end
  (``complete``) ends the run at once.
- Real-time: a running ``limit`` allocates nothing; it returns one preallocated command, rewritten in place
  every cycle (the loop's driver copies it in ``write``), and checks finiteness with one dot product with
  zeros per vector (0 · ±inf and 0 · NaN are NaN, 0 · x is 0 for every finite x), so it costs a handful of
  numpy calls on (n,) arrays.
"""

from __future__ import annotations

import collections
import math

import numpy as np

from hal.types import FloatArray, JointCommand, JointState, WriteStatus
from safety.monitors import BackgroundFaults
from safety.state import Event, RunState
from safety.verdict import Action, StopLaw, Verdict


class PassThroughSupervisor:
    """See the module docstring.

    Args:
        torque_peak: per-joint peak torque [N·m]; the written command is clipped to ±torque_peak.
        stop_law: the stop law of a requested stop (``exort.loop.stop_laws.RuckigStopLaw``), or None for
            torque off with brakes.
        divergence_rad: end a run as diverged (see the module docstring), or None to run on.

    Attributes:
        cause: why its stop began ("" while none).
        diverged: why the run diverged ("" while it has not).
        failure: the first exception the controller raised, or None.
    """

    def __init__(self, torque_peak: FloatArray, stop_law: StopLaw | None = None, *,
                 divergence_rad: float | None = None) -> None:
        self.torque_peak = np.asarray(torque_peak, dtype=float)
        self._neg_peak = -self.torque_peak
        n = len(self.torque_peak)
        self.stop_law = stop_law
        self.divergence_rad = divergence_rad
        self.background = BackgroundFaults()
        self.cause = ""
        self.diverged = ""
        self.failure: BaseException | None = None
        self._verdict = Verdict(Action.CONTROL, RunState.RUNNING)
        self._run_state = RunState.RUNNING  # = the verdict's, as the enum member (the loop asks every cycle)
        self._off = JointCommand.torque_off(n)
        self._requests: collections.deque[tuple[Event, str, str]] = collections.deque()
        self._stopping = False
        self._ended = False
        self._state: JointState | None = None
        self._pose = np.zeros(n)  # the last reference position ``limit`` saw (the pose held without a stop law)
        self._zeros = np.zeros(n)
        self._error = np.zeros(n)  # |q - q_d| of the cycle [rad]
        self._within = np.zeros(n, dtype=bool)  # |q - q_d| <= divergence_rad, per joint
        self._cmd = JointCommand(np.zeros(n))  # the running command, rewritten in place

    # ---- the protocol's properties -------------------------------------------------------------------
    @property
    def state(self) -> RunState:
        return self._run_state

    @property
    def settled(self) -> bool:
        return True

    @property
    def ended(self) -> bool:
        return self._ended

    @property
    def stop_pose(self) -> FloatArray:
        law = self.stop_law
        return law.stop_pose if self._stopping and law is not None else self._pose

    @property
    def torque_limit(self) -> FloatArray:
        return self.torque_peak

    # ---- the cycle ----------------------------------------------------------------------------------
    def check(self, cycle: int, state: JointState, *, overrun: bool = False) -> Verdict:
        self._state = state
        while self._requests:
            self.fire(*self._requests.popleft())
        first = self.background.first
        if first is not None and not self._stopping:
            self._stop(f"background worker failed: {first[1]!r}", RunState.FAULT)
        return self._verdict

    def limit(self, tau: FloatArray | None, q_ref: FloatArray | None = None) -> JointCommand:
        state, law = self._state, self.stop_law
        if self._stopping:
            if law is None or law.braking or state is None:
                return self._off
            return JointCommand(np.minimum(np.maximum(law.update(state), self._neg_peak), self.torque_peak))
        if q_ref is not None:
            np.copyto(self._pose, q_ref)
        zeros = self._zeros
        if tau is None or not math.isfinite(tau.dot(zeros)):
            if self.divergence_rad is not None:
                self._diverge("the controller raised" if tau is None else "the torque is not finite")
            return self._off
        if self.divergence_rad is not None and state is not None and q_ref is not None:
            error = np.abs(np.subtract(state.q, q_ref, out=self._error), out=self._error)
            within = np.less_equal(error, self.divergence_rad, out=self._within)  # False for NaN
            if np.count_nonzero(within) != len(within) or not math.isfinite(state.dq.dot(zeros)):
                # a NaN or an inf in q fails the bound too
                self._diverge(f"the state is not finite or max |q - q_d| > {self.divergence_rad} rad")
                return self._off
        values = self._cmd.values
        np.maximum(np.minimum(tau, self.torque_peak, out=values), self._neg_peak, out=values)  # = np.clip, cheaper
        return self._cmd

    def controller_failed(self, exc: BaseException) -> None:
        """The next ``limit(None)`` writes torque off (and ends a research run)."""
        if self.failure is None:
            self.failure = exc

    def written(self, status: WriteStatus) -> None:
        """No reaction: the status is in the telemetry row."""

    # ---- run control --------------------------------------------------------------------------------
    def fire(self, event: Event, source: str = "runtime", cause: str = "") -> bool:
        """STOP and PAUSE start its stop (HOLD), ESTOP brakes at once (ESTOP); other events change nothing.
        Returns whether the event was taken."""
        if event is Event.ESTOP:
            self._stopping = True
            self.cause = self.cause or cause
            self._set(Action.TORQUE_OFF, RunState.ESTOP)
            return True
        if event in (Event.STOP, Event.PAUSE) and not self._stopping:
            self._stop(cause, RunState.HOLD)
            return True
        return False

    def request(self, event: Event, source: str = "operator", cause: str = "") -> None:
        """Queue ``event`` for the next ``check`` (any thread; a signal handler too)."""
        self._requests.append((Event(event), source, cause))

    def complete(self) -> None:
        self._ended = True

    def finish(self, completed: bool, cause: str) -> str:
        if self.diverged:
            return f"diverged: {self.diverged}"
        if self.cause:
            return f"stopped: {self.cause}"
        return "completed"

    def report(self) -> dict[str, object]:
        return {}

    # ---- internals ----------------------------------------------------------------------------------
    def _stop(self, cause: str, after: RunState) -> None:
        self._stopping = True
        self.cause = cause
        law, state = self.stop_law, self._state
        if law is not None and state is not None:
            law.begin(state, 2)
            self._set(Action.STOP, after)
        else:
            self._set(Action.TORQUE_OFF, RunState.SAFE_OFF if after is RunState.HOLD else after)

    def _diverge(self, why: str) -> None:
        self.diverged = why
        self._ended = True
        self._set(Action.TORQUE_OFF, RunState.FAULT)

    def _set(self, action: Action, run_state: RunState) -> None:
        self._verdict.action = action
        self._verdict.run_state = self._run_state = run_state
