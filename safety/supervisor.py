"""The safety supervisor: monitors -> run state machine -> action, the stop law, and the command limiter.

Per cycle (see ``safety.verdict`` for the loop)::

    check(cycle, state, overrun)   operator requests queued since the last cycle are applied; the state
                                   monitors run; a trip fires FAULT (ESTOP for an e-stop) with the
                                   cause's configured reaction; progress events (ARMED, STOPPED,
                                   BRAKED) fire; the verdict says CONTROL, STOP or TORQUE_OFF.
    limit(tau, q_ref)              in CONTROL: the command monitors on the controller's torque (and the
                                   tracking error); a trip switches to the reaction *in this cycle*.
                                   Otherwise the stop law's torque. Always through the limiter.

What each run state commands, and a write failure (``written``): docs/safety.md, "Run states".

Operator requests (``request``) may come from any thread (socket, keyboard, signal handler): they are
queued and applied by the loop's thread at the start of the next ``check``, and the caller may wait for
the ``RunTransition``. ``fire`` applies an event at once and is for the loop's own thread (runtime: ARM,
START, STOP at the end of a session, DISABLE at exit).

A reset is refused while a cause persists: a monitor condition still present (out of the mechanical
limits, moving out of range, over-speed, a stale state, a drive fault, a background exception, an i²t
fold-back), the e-stop input still pressed, or a stop still decelerating. The refusal names them.

Every accepted or refused event and every trip is an ``EventRecord`` in the ``EventLog``.
"""

from __future__ import annotations

import collections
import enum
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hal.types import FloatArray, JointCommand, JointState, WriteStatus
from safety.events import FAULT, REFUSED, TRANSITION, WARNING, EventLog, EventRecord
from safety.interaction import InteractionMonitor
from safety.limiter import CommandLimiter
from safety.limits import Check, LimitSet
from safety.monitors import BackgroundFaults, Hit, Monitors, MonitorSettings
from safety.persisting import persisting_causes
from safety.reactions import Cause, Reaction, check_reactions
from safety.state import LATCHED, TRANSITIONS, Event, Request, RunState, RunStateMachine, RunTransition
from safety.supervisor_report import SupervisorReport
from safety.verdict import Action, StopLaw, Verdict


def _pose(state: JointState | None) -> tuple[FloatArray | None, FloatArray | None]:
    """An event record's ``q`` and ``dq``: copies of the state's (None before the first state)."""
    return (None, None) if state is None else (state.q.copy(), state.dq.copy())


class _Mode(enum.Enum):
    CONTROL = "control"
    STOP_LAW = "stop_law"
    BRAKE = "brake"


# the members the cycle compares with, as globals: ``RunState.RUNNING`` costs EnumType's __getattr__ (0.1 µs)
_CONTROL_MODE, _STOP_LAW_MODE, _OK = _Mode.CONTROL, _Mode.STOP_LAW, WriteStatus.OK
_RUNNING, _ARMING, _STOPPING = RunState.RUNNING, RunState.ARMING, RunState.STOPPING


@dataclass(frozen=True)
class SupervisorConfig:
    """Everything about the supervisor that is not a joint limit.

    Attributes:
        monitors: the monitor thresholds.
        reactions: the reaction per cause (missing causes take the safe defaults).
        arming_cycles: healthy cycles (brakes released, no flags, no trip) that ARMING needs.
    """

    monitors: MonitorSettings = field(default_factory=MonitorSettings)
    reactions: dict[Cause, Reaction] = field(default_factory=dict)
    arming_cycles: int = 20


class SafetySupervisor(SupervisorReport):
    """The real supervisor (``safety.verdict.Supervisor`` protocol). See the module docstring; ``report`` and
    ``status``: ``safety.supervisor_report``.

    Args:
        limits: the joints' limits.
        period_s: the control period [s].
        stop_law: the deceleration / hold law (``exort.loop.stop_laws.RuckigStopLaw``).
        config: thresholds, reactions, arming.
        log: the event log (default: in memory only).
        background: the exception slot of the background threads (default: a new one).
    """

    def __init__(
        self,
        limits: LimitSet,
        period_s: float,
        stop_law: StopLaw,
        *,
        config: SupervisorConfig | None = None,
        log: EventLog | None = None,
        background: BackgroundFaults | None = None,
        interaction: InteractionMonitor | None = None,
    ) -> None:
        self.config = config or SupervisorConfig()
        self.interaction = interaction
        self.paused_by = ""  # the interaction cause of the last monitor pause
        self.limits = limits
        self.n = limits.n
        self.period_s = float(period_s)
        self.reactions = check_reactions(self.config.reactions)
        self.background = background or BackgroundFaults()
        self.monitors = Monitors(limits, self.config.monitors, self.period_s, self.background)
        self.limiter = CommandLimiter(limits, self.period_s)
        self.stop_law = stop_law
        self.log = log or EventLog(limits.names)
        self.machine = RunStateMachine()
        self.torque_peak = limits.torque_peak
        self.verdict = Verdict(Action.TORQUE_OFF, self.machine.state)
        self.cycle = 0
        self.category = -1  # the active stop category (-1: none)
        self.estop_input = False  # level of an external e-stop input (the CAN issue sets it)
        self._mode = _Mode.BRAKE
        self._state: JointState | None = None
        self._requests: collections.deque[Request] = collections.deque()
        self._controller_exc: BaseException | None = None
        self._arming_count = 0
        self._resume_after_arming = False
        self._warning: set[Cause] = set()  # command-monitor causes currently warned (logged on onset only)
        self._pending_reaction = Reaction.STOP0
        self._begin_pending = False
        self._changed = False
        self._wrote_torque = False  # the last command limit() returned was torque, not the brakes
        #: what the driver says no reset clears, each named (``CanMotorInterface.persisting``: a rebooted drive);
        #: added to a refused reset's drive_fault. Called on a reset only (it allocates)
        self.drive_causes: Callable[[], list[str]] | None = None
        # the run has held (entered HOLD: the start-up checks passed, every drive in operation) since it last
        # began arming or braked (IDLE, SAFE_OFF): a drive that leaves operation while torque is written is
        # then a fault, in RUNNING, PAUSED, STOPPING and HOLD as in FAULT and ESTOP while a stop law holds
        self._armed = False

    # ---- properties ------------------------------------------------------------------------------------
    @property
    def state(self) -> RunState:
        """The run state."""
        return self.machine.state

    @property
    def settled(self) -> bool:
        """Nothing is decelerating: the brakes are on, or the stop law holds (or the controller runs)."""
        return self._mode is not _STOP_LAW_MODE or self.stop_law.settled

    @property
    def torque_limit(self) -> FloatArray:
        """The limiter's current torque ceiling per joint [N·m]."""
        return self.limiter.ceiling

    @property
    def stop_pose(self) -> FloatArray:
        """The pose the stop law holds (or last held) [rad]."""
        return self.stop_law.stop_pose

    @property
    def ended(self) -> bool:
        """Never: a supervised run ends once the loop has held its stop (``exort.loop.control_loop``)."""
        return False

    # ---- inputs from other threads -----------------------------------------------------------------
    def request(self, event: Event | str, source: str = "operator", cause: str = "") -> Request:
        """Queue ``event`` for the loop (any thread; a signal handler too). Returns the pending Request."""
        req = Request(Event(event), source, cause)
        self._requests.append(req)
        return req

    def set_estop_input(self, pressed: bool, source: str = "estop input") -> None:
        """Level of an external e-stop input: pressing queues ESTOP; while pressed a reset is refused."""
        if pressed and not self.estop_input:
            self.request(Event.ESTOP, source, "e-stop input pressed")
        self.estop_input = pressed

    def controller_failed(self, exc: BaseException) -> None:
        """The controller raised in this cycle (loop thread): ``limit`` reacts in this same cycle."""
        self._controller_exc = exc

    def written(self, status: WriteStatus) -> None:
        """What the write of this cycle's command returned (loop thread). A failure is a fault at once:
        ``driver_error`` (the backend could not send) a ``drive_fault``, ``rejected_nonfinite`` (the joint
        interface refused the command) a ``nonfinite_command``, each with its configured reaction. The
        fault is logged in this cycle; its reaction is the command of the next cycle: this cycle's command
        has been written already, and a second write in one cycle would break the drives' one-command-per-
        period exchange (one RPDO per SYNC). Real-time safe (records on a fault only)."""
        if status is _OK:
            return
        if status is WriteStatus.DRIVER_ERROR:
            self._react([Hit(Cause.DRIVE_FAULT, detail="the joint interface could not send the command")])
        else:
            self._react([Hit(Cause.NONFINITE_COMMAND, detail="the joint interface refused a non-finite command")])

    def complete(self) -> None:
        """The session reference has ended: STOP (category 2: to rest, then held), at the next check."""
        self.request(Event.STOP, "runtime", "session complete")

    # ---- the cycle -------------------------------------------------------------------------------------
    def check(self, cycle: int, state: JointState, *, overrun: bool = False) -> Verdict:
        """Requests, state monitors, progress events; returns the verdict for this cycle. Real-time safe."""
        self.cycle = cycle
        self._state = state
        self._changed = False
        if self._begin_pending:
            self._begin(state, self.category)
        while self._requests:
            req = self._requests.popleft()
            req.finish(self.fire(req.event, req.source, req.cause))
        mon = self.monitors
        # armed and torque written last cycle: every drive should be in operation (a drive that dropped out
        # of it no longer gets the command: a drive fault)
        mon.expect_powered = self._wrote_torque and self._armed
        if mon.check_state(state, overrun):
            self._react(mon.hits)
        if (inter := self.interaction) is not None and self.machine.state is _RUNNING and (
                hits := inter.check(state)):
            self._react(hits)
        if overrun and mon.elapsed_periods > 1.0:  # the drive held the last command through the gap
            self.limiter.held(mon.elapsed_periods - 1.0)
        if self.limiter.fold_onset:
            self._react([self._thermal_hit()])
        s = self.machine.state
        if s is _ARMING or s is _STOPPING:
            self._progress(state)
        if self._changed or self.verdict.entered or self._mode is _STOP_LAW_MODE:
            return self._publish()
        return self.verdict  # nothing changed since it was last published

    def limit(self, tau: FloatArray | None, q_ref: FloatArray | None = None) -> JointCommand:
        """The command to write this cycle. Real-time safe; never exceeds the torque or rate limits."""
        command = self._command(tau, q_ref)
        self._wrote_torque = not command.brake
        return command

    def _command(self, tau: FloatArray | None, q_ref: FloatArray | None) -> JointCommand:
        state = self._state
        if state is None:  # limit before any check: nothing is known, so nothing is powered
            return self.limiter.brake()
        if self._mode is _CONTROL_MODE:
            if self._controller_exc is not None or tau is None:
                exc = self._controller_exc
                self._controller_exc = None
                detail = repr(exc) if exc is not None else "no torque was given in CONTROL"
                self._react([Hit(Cause.CONTROLLER_EXCEPTION, detail=detail)])
            elif self.monitors.check_command(self.cycle, tau, state.q, q_ref):
                self._react(self.monitors.hits, command=True)
            elif self._warning:
                self._warning.clear()
            if self._mode is _CONTROL_MODE and tau is not None:
                return self.limiter.limit(tau)
            self._publish()
        if self._mode is _Mode.STOP_LAW:
            tau_stop = self.stop_law.update(state)
            if self.stop_law.braking:
                return self.limiter.brake()
            return self.limiter.limit(tau_stop)
        return self.limiter.brake()

    # ---- events ----------------------------------------------------------------------------------------
    def fire(self, event: Event, source: str = "runtime", cause: str = "") -> RunTransition:
        """Apply ``event`` now (loop thread only), log it, and set what the new state commands."""
        persisting = tuple(self.persisting()) if event is Event.RESET else ()
        before = self.machine.state
        result = self.machine.fire(event, cause, persisting)
        mono, wall = EventLog.stamp()
        if event is Event.ESTOP and result.accepted:
            q, dq = _pose(self._state)
            self.log.record(EventRecord(
                FAULT, self.cycle, mono, wall, before, result.after, cause=Cause.ESTOP.value, source=source,
                event=event.value, reaction=self.reactions[Cause.ESTOP].value, detail=cause,
                q=q, dq=dq,
            ))
        self.log.record(EventRecord(
            TRANSITION if result.accepted else REFUSED, self.cycle, mono, wall, result.before, result.after,
            cause=cause, source=source, event=event.value, detail=result.reason,
        ))
        if result.accepted:
            self._enter(result, cause)
            self._publish()
        return result

    def persisting(self) -> list[str]:
        """The causes that still hold now (each named), which refuse a reset (``safety.persisting``)."""
        return persisting_causes(self, self._state)

    # ---- internals -------------------------------------------------------------------------------------
    def _react(self, hits: list[Hit], *, command: bool = False) -> None:
        """Log each trip and fire FAULT with the most severe reaction among them.

        Command-monitor trips whose reaction is ``warn`` repeat every cycle while the condition lasts:
        they are logged on onset only (``_warning``). State-monitor trips are onsets already. A ``yield``
        trip pauses a running session (PAUSE) unless a stop is due as well.
        """
        worst: Reaction | None = None
        worst_cause = ""
        warnings: set[Cause] = set()
        mono, wall = EventLog.stamp()
        before = self.machine.state
        fault_after = TRANSITIONS.get((before, Event.FAULT), before)
        pause_after = TRANSITIONS.get((before, Event.PAUSE), before)
        yielded = ""
        for hit in hits:
            reaction = self.reactions[hit.cause]
            if reaction is Reaction.YIELD:
                yielded = yielded or hit.cause.value
            if reaction is Reaction.WARN and command:
                warnings.add(hit.cause)
                if hit.cause in self._warning:
                    continue
            q, dq = _pose(self._state)
            self.log.record(EventRecord(
                WARNING if reaction in (Reaction.WARN, Reaction.YIELD) else FAULT, self.cycle, mono, wall, before,
                {Reaction.WARN: before, Reaction.YIELD: pause_after}.get(reaction, fault_after),
                cause=hit.cause.value, source="monitor",
                reaction=reaction.value, joint=hit.joint, value=hit.value, limit=hit.limit, check=hit.check,
                detail=hit.detail, q=q, dq=dq,
            ))
            stops = reaction is not Reaction.WARN and reaction is not Reaction.YIELD
            if stops and (worst is None or reaction.category < worst.category):
                worst, worst_cause = reaction, hit.cause.value
        if command:
            self._warning = warnings
        if worst is not None:
            self._pending_reaction = worst
            self.fire(Event.FAULT, "monitor", worst_cause)
        elif yielded and before is RunState.RUNNING:
            self.paused_by = yielded
            self.fire(Event.PAUSE, "monitor", yielded)

    def _thermal_hit(self) -> Hit:
        lim = self.limiter
        j = int(np.argmax(lim.thermal / lim.budget))
        return Hit(Cause.THERMAL, j, float(lim.thermal[j]), float(lim.budget[j]), Check.THERMAL)

    def _enter(self, tr: RunTransition, cause: str) -> None:
        """Set the mode for the state just entered (``tr.after``)."""
        after, event = tr.after, tr.event
        self._changed = self._changed or tr.before is not after
        if self.interaction is not None and tr.before is RunState.RUNNING and after is not RunState.RUNNING:
            self.interaction.reset()  # the interaction monitors' streaks start over when it runs again
        state = self._state
        if after is RunState.IDLE or after is RunState.SAFE_OFF:
            self._mode, self.category = _Mode.BRAKE, -1
            self._armed = False
            self._resume_after_arming = False
            if event is Event.RESET:
                self.verdict.cause = ""
        elif after is RunState.RUNNING:
            self._mode, self.category = _Mode.CONTROL, -1
        elif after is RunState.ARMING:
            self._armed = False
            self._arming_count = 0
            self._resume_after_arming = event is Event.RESUME
            self._begin(state, 2)
        elif after is RunState.PAUSED:
            self._begin(state, 2)
        elif after is RunState.STOPPING:
            self._begin(state, self.reactions[Cause.STOP].category)
        elif after is RunState.HOLD:
            self._armed = True
            if self._mode is not _Mode.STOP_LAW:
                self._begin(state, 2)
            if self._resume_after_arming:
                self._resume_after_arming = False
                self.fire(Event.START, "supervisor", "resume after arming")
        elif event is Event.ESTOP or event is Event.FAULT:
            reaction = self.reactions[Cause.ESTOP] if event is Event.ESTOP else self._pending_reaction
            self.verdict.cause = cause
            self._apply_stop(state, reaction.category)

    def _apply_stop(self, state: JointState | None, category: int) -> None:
        if self._mode is _Mode.BRAKE:
            return  # brakes engaged already: a fault never releases them
        if category == 0:
            self._mode, self.category = _Mode.BRAKE, 0
        elif self._mode is _Mode.STOP_LAW:
            if category < self.category:
                self.stop_law.escalate(category)
                self.category = category
        else:
            self._begin(state, category)

    def _begin(self, state: JointState | None, category: int) -> None:
        if category == 0:
            self._mode, self.category = _Mode.BRAKE, 0
            return
        self._mode, self.category = _Mode.STOP_LAW, category
        if state is None:  # fired before the first check: begin with the first measured state
            self._begin_pending = True
            return
        self.stop_law.begin(state, category)
        self._begin_pending = False

    def _progress(self, state: JointState) -> None:
        s = self.machine.state
        if s is RunState.ARMING:
            healthy = not state.status.any() and not self.monitors.hits and self.stop_law.settled
            self._arming_count = self._arming_count + 1 if healthy else 0
            if self._arming_count >= self.config.arming_cycles:
                self.fire(Event.ARMED, "supervisor", "start-up checks passed")
        elif s is RunState.STOPPING and self.stop_law.settled:
            self.fire(Event.BRAKED if self.stop_law.braking else Event.STOPPED, "supervisor", "at rest")

    def _publish(self) -> Verdict:
        v = self.verdict
        mode = self._mode
        if mode is _Mode.CONTROL:
            v.action = Action.CONTROL
        elif mode is _Mode.STOP_LAW and not self.stop_law.braking:
            v.action = Action.STOP
        else:
            v.action = Action.TORQUE_OFF
        v.run_state = self.machine.state
        v.entered = self._changed
        v.category = self.category
        return v

    # ---- the run's end (off the cycle) -------------------------------------------------------------
    def finish(self, completed: bool, cause: str) -> str:
        """How a supervised run ended; from HOLD the joints are then disabled (SAFE_OFF, brakes)."""
        s = self.machine.state
        if s in LATCHED:
            return f"{s.value.lower()}: {'; '.join(self.machine.causes)}"
        if s is RunState.HOLD:
            self.fire(Event.DISABLE, "runtime", "end of run")
        if s is RunState.PAUSED and self.paused_by:
            return f"paused: {self.paused_by}"
        if completed:
            return "completed"
        return f"stopped: {cause}" if cause else f"stopped in {s.value}"
