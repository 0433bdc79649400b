"""Fault-injection drills for ``exort run --inject KIND@TIME[:JOINT]`` (simulator only).

Kinds: ``nan`` (the controller's output on JOINT is NaN), ``push`` (a hand pushes JOINT out of the
patient's range), ``freeze`` (the joint interface repeats its last sample for 0.5 s), ``overrun`` (every
cycle sleeps 2.5 control periods for 0.2 s), ``controller_exception``, ``estop`` (an e-stop request) and
``saturate`` (the patient holds JOINT while the controller's output ramps to 2.5 × its peak). TIME is in
seconds of session time, before the session's planned end; JOINT a name or an index (default 0), only for
nan, push and saturate. Each kind in full: ``docs/safety.md`` (Drills).

``FaultDrill.report`` lists each injection with the cycle it took effect, the first fault after it (cycle,
cause, reaction: whichever monitor saw it first), the first trip of the monitor made for that kind
(``monitor_cycle``; a push may trip the tracking-error bound before it leaves the range of motion), and
the final run state; these go into the summary JSON. Hooks used by the loop: ``tick`` (every cycle,
first), ``sensor`` (after the read), ``late`` (overrun), the wrapped
controller (``wrap_controller``) and ``external_torque`` (the plant's ``joint_torque``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from exort.controllers.base import Controller
from exort.trajectory.reference import Reference
from hal.errors import ConfigError
from hal.types import FloatArray, JointState
from safety.limits import LimitSet
from safety.reactions import Cause
from safety.state import Event
from safety.supervisor import SafetySupervisor
from safety.verdict import Supervisor

KINDS = ("nan", "push", "freeze", "overrun", "controller_exception", "estop", "saturate")
#: the kinds that act on one joint (the others act on the whole arm, the loop or the supervisor)
JOINT_KINDS = ("nan", "push", "saturate")

#: the monitors whose trip counts as detecting each kind
EXPECTED: dict[str, frozenset[Cause]] = {
    "nan": frozenset({Cause.NONFINITE_COMMAND}),
    "push": frozenset({Cause.POSITION_ROM, Cause.POSITION_LIMIT, Cause.OVERSPEED}),
    "freeze": frozenset({Cause.STALE_STATE}),
    "overrun": frozenset({Cause.OVERRUN_STREAK}),
    "controller_exception": frozenset({Cause.CONTROLLER_EXCEPTION}),
    "estop": frozenset({Cause.ESTOP}),
    "saturate": frozenset({Cause.TORQUE_SATURATION}),
}

PUSH_STIFFNESS, PUSH_DAMPING, PUSH_SPEED, PUSH_BEYOND = 3000.0, 30.0, 0.5, 0.1
HOLD_STIFFNESS, HOLD_DAMPING, SATURATE_S, SATURATE_FACTOR = 2000.0, 30.0, 1.0, 2.5
FREEZE_S, OVERRUN_S, OVERRUN_FACTOR = 0.5, 0.2, 2.5


@dataclass
class Injection:
    """One ``KIND@TIME[:JOINT]``."""

    spec: str
    kind: str
    time: float
    joint: int
    cycle: int | None = None  # the cycle it took effect in


def parse_inject(spec: str, joint_names: list[str]) -> Injection:
    """Parse ``KIND@TIME[:JOINT]``; ConfigError names the spec and what is wrong."""
    kind, sep, rest = spec.partition("@")
    if not sep:
        raise ConfigError(f"--inject {spec!r}: expected KIND@TIME[:JOINT], e.g. nan@2.5:elbow_flexion")
    if kind not in KINDS:
        raise ConfigError(f"--inject {spec!r}: unknown kind {kind!r}; kinds: {', '.join(KINDS)}")
    t_text, _, joint_text = rest.partition(":")
    try:
        t = float(t_text)
    except ValueError:
        raise ConfigError(f"--inject {spec!r}: TIME {t_text!r} is not a number of seconds") from None
    if not (np.isfinite(t) and t >= 0):
        raise ConfigError(f"--inject {spec!r}: TIME {t_text} must be a finite number of seconds >= 0")
    joint = 0
    if joint_text and kind not in JOINT_KINDS:
        raise ConfigError(f"--inject {spec!r}: {kind} does not act on one joint, so it takes no :{joint_text}; "
                          f"a JOINT is for {', '.join(JOINT_KINDS)}")
    if joint_text:
        if joint_text in joint_names:
            joint = joint_names.index(joint_text)
        elif joint_text.isdigit() and int(joint_text) < len(joint_names):
            joint = int(joint_text)
        else:
            raise ConfigError(f"--inject {spec!r}: unknown joint {joint_text!r}; joints: {', '.join(joint_names)}")
    return Injection(spec, kind, t, joint)


def check_within(injections: list[Injection], duration_s: float, session: str = "the session") -> None:
    """Refuse an injection at or after the end of ``session`` (``duration_s``, its planned duration [s]): it
    would never take effect, and the drill would only report it as not detected."""
    for inj in injections:
        if inj.time >= duration_s:
            raise ConfigError(f"--inject {inj.spec!r}: TIME {inj.time:g} s is at or after the end of {session} "
                              f"({duration_s:.3f} s planned); it must be earlier")


class DrillError(RuntimeError):
    """The exception the ``controller_exception`` drill raises inside the controller."""


class FaultDrill:
    """The injections of one run. See the module docstring.

    Args:
        injections: parsed ``--inject`` specs.
        limits: the supervisor's limits (push direction and target, peak torque, rate limit).
        period_s: the control period [s].
        lockstep: True under the lockstep scheduler (``overrun`` then reports the late cycles itself).
    """

    def __init__(self, injections: list[Injection], limits: LimitSet, period_s: float, lockstep: bool) -> None:
        self.injections = injections
        self.limits = limits
        self.period_s = period_s
        self.lockstep = lockstep
        self.t = 0.0
        self.cycle = 0
        self.plant: Any = None  # set by ``attach_plant`` (push and saturate act through it)
        self._last_state: JointState | None = None
        self._frozen: JointState | None = None
        self._push: dict[int, tuple[float, float, float]] = {}  # injection index -> (q0, direction, target)
        self._hold: dict[int, float] = {}  # injection index -> the pose the spasm holds
        self._zeros = np.zeros(limits.n)

    def attach_plant(self, plant: Any) -> None:
        """The simulated plant whose joint torque ``external_torque`` is (read for q, q̇)."""
        self.plant = plant

    def _active(self, kind: str, duration: float = float("inf")) -> list[tuple[int, Injection]]:
        return [(i, inj) for i, inj in enumerate(self.injections)
                if inj.kind == kind and inj.time <= self.t < inj.time + duration]

    # ---- loop hooks ---------------------------------------------------------------------------------------
    def tick(self, cycle: int, t: float, supervisor: Supervisor) -> None:
        """Start of every cycle: note the cycles injections take effect; send the e-stop drills."""
        self.cycle, self.t = cycle, t
        for inj in self.injections:
            if inj.cycle is None and t >= inj.time:
                inj.cycle = cycle
                if inj.kind == "estop":
                    supervisor.request(Event.ESTOP, "inject", f"drill {inj.spec}")

    def sensor(self, state: JointState) -> JointState:
        """After the read: ``freeze`` repeats the last sample before it began."""
        if self._active("freeze", FREEZE_S):
            if self._frozen is None:
                self._frozen = self._last_state if self._last_state is not None else state
            return self._frozen
        self._frozen = None
        self._last_state = state
        return state

    def late(self) -> bool:
        """``overrun``: make this cycle slow; True when the drill must report it late (lockstep)."""
        if not self._active("overrun", OVERRUN_S):
            return False
        time.sleep(OVERRUN_FACTOR * self.period_s)
        return self.lockstep

    def external_torque(self, t: float) -> FloatArray:
        """The plant's external joint torque [N·m] (``push`` and the ``saturate`` spasm)."""
        plant = self.plant
        if plant is None:
            return self._zeros
        tau = np.zeros(self.limits.n)
        for i, inj in self._active("push"):
            j = inj.joint
            if i not in self._push:
                q0 = float(plant.q[j])
                up = self.limits.rom_hi[j] - q0 <= q0 - self.limits.rom_lo[j]
                direction = 1.0 if up else -1.0
                target = (self.limits.rom_hi[j] if up else self.limits.rom_lo[j]) + direction * PUSH_BEYOND
                self._push[i] = (q0, direction, target)
            q0, direction, target = self._push[i]
            hand = q0 + direction * PUSH_SPEED * (self.t - inj.time)
            if direction * (hand - target) < 0:  # still pushing; past the target the hand lets go
                tau[j] += PUSH_STIFFNESS * (hand - plant.q[j]) + PUSH_DAMPING * (direction * PUSH_SPEED - plant.dq[j])
        for i, inj in self._active("saturate", SATURATE_S):
            j = inj.joint
            q_hold = self._hold.setdefault(i, float(plant.q[j]))
            tau[j] += -HOLD_STIFFNESS * (plant.q[j] - q_hold) - HOLD_DAMPING * plant.dq[j]
        return tau

    def wrap_controller(self, controller: Controller) -> Controller:
        """The controller with the ``nan``, ``controller_exception`` and ``saturate`` drills applied."""
        return _DrilledController(controller, self)

    # ---- report ---------------------------------------------------------------------------------------------
    def report(self, supervisor: SafetySupervisor) -> list[dict[str, Any]]:
        """Each injection: when it took effect, when and by what it was detected, the reaction, the state."""
        names = supervisor.limits.names
        faults = [r for r in supervisor.log.records if r.kind == "fault"]
        out = []
        expected_causes = {k: {c.value for c in v} for k, v in EXPECTED.items()}
        for inj in self.injections:
            first = by_monitor = None
            if inj.cycle is not None:
                after = [r for r in faults if r.cycle >= inj.cycle]
                first = after[0] if after else None
                by_monitor = next((r for r in after if r.cause in expected_causes[inj.kind]), None)
            out.append({
                "inject": inj.spec,
                "kind": inj.kind,
                "time_s": inj.time,
                "joint": names[inj.joint],
                "inject_cycle": inj.cycle,
                "detected_cycle": None if first is None else first.cycle,
                "latency_cycles": None if first is None or inj.cycle is None else first.cycle - inj.cycle,
                "detected_by": None if first is None else first.cause,
                "reaction": None if first is None else first.reaction,
                "state_after": None if first is None else first.after,
                "message": None if first is None else first.message(names),
                "monitor": sorted(expected_causes[inj.kind]),
                "monitor_cycle": None if by_monitor is None else by_monitor.cycle,
                "monitor_cause": None if by_monitor is None else by_monitor.cause,
                "final_state": str(supervisor.state),
            })
        return out


class _DrilledController(Controller):
    """A controller with drills applied to its output (the ``Controller`` protocol)."""

    def __init__(self, inner: Controller, drill: FaultDrill) -> None:
        self.inner = inner
        self.drill = drill
        self.name = inner.name
        self._ramp_start: dict[int, float] = {}
        self._drilled: list[int] = []  # joints whose output a drill replaced in the last update
        self._own: FloatArray = np.zeros(0)  # the law's own output of the last drilled update

    def reset(self, state: JointState, ref: Reference) -> None:
        self.inner.reset(state, ref)

    def diagnostics(self) -> dict[str, FloatArray]:
        return self.inner.diagnostics()

    def track(self, applied: FloatArray) -> None:
        """The written torque to the law's anti-windup, except on joints a drill overrode this cycle:
        there the law keeps its own request (the drill's torque is not the law's to integrate from)."""
        if self._drilled:
            applied = np.array(applied, dtype=float)
            applied[self._drilled] = self._own[self._drilled]
        self.inner.track(applied)

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        d = self.drill
        if d._active("controller_exception"):
            raise DrillError("injected controller exception (drill)")
        tau = self.inner.update(t, state, ref, dt)
        nan = d._active("nan")
        sat = d._active("saturate", SATURATE_S)
        self._drilled = [inj.joint for _, inj in sat + nan]
        if not self._drilled:
            return tau
        self._own = tau
        tau = np.array(tau, dtype=float)
        for i, inj in sat:
            j = inj.joint
            start = self._ramp_start.setdefault(i, float(tau[j]))
            peak = d.limits.torque_peak[j]
            tau[j] = min(start + d.limits.torque_rate_max[j] * (d.t - inj.time), SATURATE_FACTOR * peak)
        for _, inj in nan:
            tau[inj.joint] = np.nan
        return tau
