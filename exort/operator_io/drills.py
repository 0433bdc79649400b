"""Fault-injection drills for ``exort run --inject KIND@TIME[:JOINT]`` (simulator only).

Kinds: ``nan`` (the controller's output on JOINT is NaN), ``push`` (a hand pushes JOINT out of the
patient's range with a bounded torque), ``freeze`` (the joint interface repeats its last sample for 0.5 s),
``overrun`` (every cycle sleeps 2.5 control periods for 0.2 s), ``controller_exception``, ``estop`` (an
e-stop request) and ``saturate`` (the controller's command on JOINT at its peak torque while the patient
holds the joint). TIME is in seconds of session time, before the session's planned end; JOINT a name or an
index (default 0), only for nan, push and saturate. Each kind in full: ``docs/safety.md`` (Drills).

Each drill targets a monitor (``TARGETS``) and states within how many cycles of taking effect it must trip
(``deadline_cycles``). ``FaultDrill.report`` lists each injection with the cycle it took effect, the first
fault after it, the first trip of its monitor, and whether it passed: its monitor tripped by the deadline,
with its configured reaction, and the measured state stayed finite; a drill that failed says why. Hooks used
by the loop: ``tick`` (every cycle, first), ``sensor`` (after the read), ``late`` (overrun), the wrapped
controller (``wrap_controller``) and ``external_torque`` (the plant's ``joint_torque``). Units: s, rad,
rad/s, N·m.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from exort.controllers.base import Controller
from exort.trajectory.reference import Reference
from hal.errors import ConfigError
from hal.types import FloatArray, JointState
from safety.events import FAULT, WARNING, EventRecord
from safety.limits import LimitSet
from safety.reactions import Cause, Reaction
from safety.state import LATCHED, Event, RunState
from safety.supervisor import SafetySupervisor
from safety.verdict import Supervisor

KINDS = ("nan", "push", "freeze", "overrun", "controller_exception", "estop", "saturate")
#: the kinds that act on one joint (the others act on the whole arm, the loop or the supervisor)
JOINT_KINDS = ("nan", "push", "saturate")

#: the monitors whose trip counts as detecting each kind
TARGETS: dict[str, frozenset[Cause]] = {
    "nan": frozenset({Cause.NONFINITE_COMMAND}),
    "push": frozenset({Cause.POSITION_ROM, Cause.POSITION_LIMIT, Cause.OVERSPEED}),
    "freeze": frozenset({Cause.STALE_STATE}),
    "overrun": frozenset({Cause.OVERRUN_STREAK}),
    "controller_exception": frozenset({Cause.CONTROLLER_EXCEPTION}),
    "estop": frozenset({Cause.ESTOP}),
    # the person holding the joint against the saturated command is also a catch or an interaction over-torque:
    # with the patient profile's interaction bound (the default profile's) one of those may trip first
    "saturate": frozenset({Cause.TORQUE_SATURATION, Cause.INTERACTION_TORQUE, Cause.SPASTICITY_CATCH}),
}

#: push: the hand's torque rises to PUSH_FACTOR × the joint's peak in PUSH_RISE_S, only while the joint moves
#: out slower than PUSH_SPEED [rad/s] (a hand pushes no faster than it moves), until PUSH_BEYOND [rad] beyond
#: the trip point or PUSH_S [s]
PUSH_FACTOR, PUSH_RISE_S, PUSH_SPEED, PUSH_BEYOND, PUSH_S = 1.5, 0.1, 1.0, 0.1, 2.0
SATURATE_S, FREEZE_S, OVERRUN_S, OVERRUN_FACTOR = 1.0, 0.5, 0.2, 2.5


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
        self._freezes = any(inj.kind == "freeze" for inj in injections)
        self._frozen: JointState | None = None
        self._push: dict[int, tuple[float, float]] = {}  # injection index -> (direction, release point)
        self._let_go: set[int] = set()  # pushes whose hand has let go
        self._spasm: dict[int, float] = {}  # joint -> the law's own torque (clamped) in the drilled command
        self._supervisor: Supervisor | None = None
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
        self._supervisor = supervisor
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
        if self._freezes:  # a copy: a driver may rewrite its state at the next read (hal.types.JointState)
            self._last_state = state.copy()
        return state

    def late(self) -> bool:
        """``overrun``: make this cycle slow; True when the drill must report it late (lockstep)."""
        if not self._active("overrun", OVERRUN_S):
            return False
        time.sleep(OVERRUN_FACTOR * self.period_s)
        return self.lockstep

    def external_torque(self, t: float) -> FloatArray:
        """The plant's external joint torque [N·m]: the ``push`` hand and the ``saturate`` spasm, each bounded
        by a multiple of the joint's peak torque. Read once per sub-step; the state it reads is the plant's at
        the start of the control period, so no term feeds the state back stiffly."""
        plant = self.plant
        if plant is None:
            return self._zeros
        tau = np.zeros(self.limits.n)
        for i, inj in self._active("push", PUSH_S):
            tau[inj.joint] += self._push_torque(i, inj)
        if self._supervisor is not None and self._supervisor.state is RunState.RUNNING:
            # the command now applied is the drilled controller's: the patient holds the joint against the
            # torque the drill added to the law's own (|spasm| <= 2 x peak)
            for j, own in self._spasm.items():
                tau[j] -= plant.tau_applied[j] - own
        return tau

    def _push_torque(self, i: int, inj: Injection) -> float:
        """The hand of push ``i`` on its joint [N·m]: toward the nearer trip point, let go once beyond it."""
        plant, lim, j = self.plant, self.limits, inj.joint
        if i not in self._push:
            q0 = float(plant.q[j])
            up = lim.rom_hi[j] - q0 <= q0 - lim.rom_lo[j]
            direction = 1.0 if up else -1.0
            self._push[i] = (direction, (lim.rom_hi[j] if up else lim.rom_lo[j]) + direction * PUSH_BEYOND)
        direction, release = self._push[i]
        if i in self._let_go or direction * (plant.q[j] - release) >= 0:
            self._let_go.add(i)
            return 0.0
        if direction * plant.dq[j] >= PUSH_SPEED:
            return 0.0
        return direction * PUSH_FACTOR * lim.torque_peak[j] * min(1.0, (self.t - inj.time) / PUSH_RISE_S)

    def wrap_controller(self, controller: Controller) -> Controller:
        """The controller with the ``nan``, ``controller_exception`` and ``saturate`` drills applied."""
        return _DrilledController(controller, self)

    # ---- report ---------------------------------------------------------------------------------------------
    def deadline_cycles(self, inj: Injection, supervisor: SafetySupervisor) -> int:
        """Within how many cycles of taking effect the monitor ``inj`` targets must trip: at once for nan,
        controller_exception and estop; the streak for freeze and overrun (a late cycle follows the slow one
        under the real-time scheduler); the ramp to the peak at the rate limit plus the saturation time for
        saturate; the whole push for push."""
        period, mon = self.period_s, supervisor.monitors
        if inj.kind == "push":
            return math.ceil(PUSH_S / period)
        if inj.kind == "freeze":
            return mon.settings.stale_cycles - 1
        if inj.kind == "overrun":
            return mon.settings.overrun_streak
        if inj.kind == "saturate":
            j = inj.joint
            ramp = math.ceil(self.limits.torque_peak[j] / (self.limits.torque_rate_max[j] * period)) + 1
            return ramp + mon.saturation_cycles - 1
        return 0

    def report(self, supervisor: SafetySupervisor) -> list[dict[str, Any]]:
        """Each injection: when it took effect, when and by what it was detected, the reaction, the state,
        and whether it passed (``passed``, with the reason in ``verdict``)."""
        names = supervisor.limits.names
        trips = [r for r in supervisor.log.records if r.kind in (FAULT, WARNING)]
        out = []
        for inj in self.injections:
            targets = {c.value for c in TARGETS[inj.kind]}
            after = [r for r in trips if inj.cycle is not None and r.cycle >= inj.cycle]
            faults = [r for r in after if r.kind == FAULT]
            first = faults[0] if faults else None
            by_monitor = next((r for r in after if r.cause in targets), None)
            deadline = self.deadline_cycles(inj, supervisor)
            passed, verdict = _judge(inj, targets, deadline, by_monitor, first, after, supervisor)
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
                "monitor": sorted(targets),
                "monitor_cycle": None if by_monitor is None else by_monitor.cycle,
                "monitor_cause": None if by_monitor is None else by_monitor.cause,
                "deadline_cycles": deadline,
                "passed": passed,
                "verdict": verdict,
                "final_state": str(supervisor.state),
            })
        return out


def _judge(inj: Injection, targets: set[str], deadline: int, by_monitor: EventRecord | None,
           first: EventRecord | None, after: list[EventRecord], supervisor: SafetySupervisor) -> tuple[bool, str]:
    """Whether a drill passed, and one line saying why or why not."""
    monitor = " or ".join(sorted(targets))
    if inj.cycle is None:
        return False, f"{inj.spec}: never took effect (the run ended first)"
    if by_monitor is None or by_monitor.cycle - inj.cycle > deadline:
        seen = "never tripped" if by_monitor is None else f"tripped only after {by_monitor.cycle - inj.cycle} cycles"
        other = "" if first is None else f"; the first fault was {first.cause} after {first.cycle - inj.cycle} cycles"
        return False, f"{inj.spec}: {monitor} {seen}, not within {deadline} cycles{other}"
    latency = by_monitor.cycle - inj.cycle
    reaction = supervisor.reactions[Cause(by_monitor.cause)]
    settled = by_monitor.after == RunState.PAUSED if reaction is Reaction.YIELD else by_monitor.after in LATCHED
    if by_monitor.reaction != reaction.value or (reaction is not Reaction.WARN and not settled):
        return False, (f"{inj.spec}: {by_monitor.cause} tripped after {latency} cycles but its reaction "
                       f"{reaction.value} did not follow (state {by_monitor.after})")
    broken = next((r for r in after if r.cause == Cause.NONFINITE_STATE.value), None)
    if broken is not None and Cause.NONFINITE_STATE.value not in targets:
        return False, (f"{inj.spec}: the measured state became non-finite after "
                       f"{broken.cycle - inj.cycle} cycles: the drill broke the simulation")
    return True, f"{inj.spec}: {by_monitor.cause} tripped after {latency} cycles (within {deadline}), {reaction.value}"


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
        d._spasm.clear()
        if not self._drilled:
            return tau
        self._own = tau
        tau = np.array(tau, dtype=float)
        for i, inj in sat:  # from the law's own torque to the peak in its direction, at the rate limit
            j = inj.joint
            peak = float(d.limits.torque_peak[j])
            own = min(max(float(tau[j]), -peak), peak)
            start = self._ramp_start.setdefault(i, own)
            sign = 1.0 if start >= 0 else -1.0
            tau[j] = sign * min(abs(start) + d.limits.torque_rate_max[j] * (d.t - inj.time), peak)
            d._spasm[j] = own
        for _, inj in nan:
            tau[inj.joint] = np.nan
        return tau
