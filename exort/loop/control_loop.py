"""The control loop: joints, supervisor, reference, controller and telemetry, one cycle per period.

One cycle (``ControlLoop.step``), in DESIGN.md's order (the supervisor protocol: ``safety.verdict``)::

    state   = joints.read()                                    phase "read"
              state.tau_interaction: the driver's sensor, else the interaction observer's estimate
    verdict = supervisor.check(cycle, state, overrun=late)     phase "safety"
    CONTROL:  ref = reference.next(dt)                         phase "reference"
              tau = controller.update(t, state, ref, dt)       phase "control"
              cmd = supervisor.limit(tau, ref.q); controller.track(cmd.values)
    else:     cmd = supervisor.limit(None)                     (its stop law or the brakes)
    supervisor.written(joints.write(cmd))                      phase "write"
    one row into the telemetry ring, or into the sampler       phase "telemetry"

The same loop runs therapy sessions (``safety.supervisor.SafetySupervisor``) and research simulation
(``safety.pass_through.PassThroughSupervisor``, lockstep), where a ``CycleSampler`` that keeps only what
the traces need takes the ring row's place (``exort.research.simulate``). Run states, resuming and how a
run ends: docs/control-loop.md. Units: t [s] from the period count (t_k = k · period), dt [s] one period, rad, N·m.

Real-time: ``step`` allocates only small numpy temporaries, does no I/O and raises nothing for bad values
(a controller's exception goes to ``supervisor.controller_failed``); telemetry and totals go into
preallocated arrays (``exort.loop.row_writer``, ``exort.loop.totals``).
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from exort.controllers.base import Controller
from exort.loop.hooks import CycleSampler, Drill, InteractionObserver, Watched
from exort.loop.resume import CatchUp
from exort.loop.row_writer import RowWriter
from exort.loop.scheduler import Scheduler
from exort.loop.totals import RingTotals, RunTotals
from exort.model import RobotModel
from exort.telemetry.ring import ACTIONS, PHASES, RUN_STATE_CODES, WRITE_STATUSES, Ring, loop_layout
from exort.trajectory.reference import Reference, ReferenceSource
from hal.errors import HalError
from hal.interface import JointInterface, Lifecycle
from hal.types import FloatArray, JointCommand, JointState, WriteStatus
from safety.state import LATCHED, Event, RunState
from safety.verdict import Action, Supervisor, Verdict

#: the run states a run may end in (at rest: held, braked, or latched); tuples, for ``in`` by identity
_END_STATES = (RunState.HOLD, RunState.SAFE_OFF, RunState.IDLE, RunState.FAULT, RunState.ESTOP)
_AT_REST = (RunState.HOLD, RunState.SAFE_OFF, RunState.IDLE)

#: the members in code order (ACTIONS, WRITE_STATUSES): ``tuple.index`` finds a member by identity in C, where a
#: dict keyed by members would call Enum.__hash__ (Python) every cycle
_ACTION_ORDER = tuple(sorted(Action, key=lambda a: ACTIONS.index(a.value)))
_WRITE_ORDER = tuple(sorted(WriteStatus, key=lambda w: WRITE_STATUSES.index(w.value)))
_RUN_STATE_CODE = RUN_STATE_CODES.get  # ring.run_state_code without its Python call
#: the enum members the cycle compares with, as module globals: on Python 3.11 ``Action.CONTROL`` goes through
#: EnumType's ``__getattr__`` hook (about 0.1 µs), a global lookup costs a tenth of that
_CONTROL = Action.CONTROL
_PAUSED, _RUNNING, _ARMING, _HOLD, _SAFE_OFF = (RunState.PAUSED, RunState.RUNNING, RunState.ARMING, RunState.HOLD,
                                                RunState.SAFE_OFF)


class ControlLoop:
    """The cycle of the module docstring, paced by a ``Scheduler``.

    Args:
        joints: the joint interface, configured (INACTIVE) or active; ``run`` activates it.
        controller: the control law (``reset`` is called here with the initial state).
        reference: the reference source (``start`` is called here with the measured state).
        supervisor: the safety hook (``safety.verdict.Supervisor``).
        robot: the nominal model (limits of the move back onto the reference when the source sets none).
        scheduler: the pacing policy; its period is the control period.
        ring_capacity: rows of the telemetry ring [rows].
        hold_s: how long a run holds at rest after its stop before it ends [s].
        drill: fault-injection hooks, or None.
        sampler: takes each cycle's telemetry instead of the ring (which then stays empty), or None.
        observer: the sensorless interaction-torque estimate (``MomentumObserver``) that fills
            ``state.tau_interaction`` when the driver has no sensor (None: left NaN).

    Attributes:
        ring: the telemetry ring; consumers call ``ring.reader(name)`` before ``run``.
        totals: ``RunTotals`` of the rows in the ring so far (none with a ``sampler``).
        cause: why the loop was asked to stop ("" while running normally).
    """

    def __init__(
        self,
        joints: JointInterface,
        controller: Controller,
        reference: ReferenceSource,
        supervisor: Supervisor,
        robot: RobotModel,
        scheduler: Scheduler,
        *,
        ring_capacity: int = 8192,
        hold_s: float = 1.0,
        drill: Drill | None = None,
        sampler: CycleSampler | None = None,
        observer: InteractionObserver | None = None,
    ) -> None:
        if joints.lifecycle not in (Lifecycle.INACTIVE, Lifecycle.ACTIVE):
            raise ValueError(f"joints must be configured before building the loop; they are {joints.lifecycle.value}")
        self.joints, self.controller, self.reference = joints, controller, reference
        self.supervisor, self.robot, self.scheduler, self.drill = supervisor, robot, scheduler, drill
        self.n = joints.n
        self.period_s = scheduler.period_ns / 1e9
        self.hold_s = hold_s
        self.watched: list[Watched] = []
        self.cycle = self.periods = 0
        self.t = 0.0
        self.cause = ""
        self._init_run_state()
        limits = reference.motion_limits
        self._catchup = CatchUp(self.n, *(limits if limits is not None else (
            0.3 * robot.velocity_limit, np.full(self.n, 2.0), np.full(self.n, 20.0))))
        self._zeros = np.zeros(self.n)
        self._no_errors = np.zeros(2 * self.n)  # a row's e and de (adjacent channels), left to the ring's readers
        self._phase_ns = np.zeros(len(PHASES), dtype=np.int64)
        self._telemetry_ns = 0  # the telemetry phase of the previous cycle [ns], for this cycle's row

        self.observer = observer
        self._nan = np.full(self.n, np.nan)
        state = joints.read()
        self._observed_ns = state.stamp_ns
        if observer is not None:
            observer.reset(state.q, state.dq)
        self._interaction(state)
        self.ref = reference.start(state.q, state.dq)
        self._control_ref = self.ref  # the last reference the controller tracked (frozen while stopped)
        controller.reset(state, self.ref)
        self.state = state
        self._hold_ref = Reference.hold(self.ref.q)  # the reference while stopped: the supervisor's stop pose

        diag = controller.diagnostics()
        self.layout = loop_layout(joints.joint_names, {k: int(np.size(v)) for k, v in diag.items()})
        self.ring = Ring(self.layout, ring_capacity)
        self._totals = RingTotals(self.ring, self.n)
        self._rows = RowWriter(self.ring, self.n, diag)
        self._write_row = self._rows.write  # bound once: called every cycle
        self._pushed = self._totals.pushed
        self._sampler = sampler
        if sampler is not None:
            sampler.start(diag)

    def _init_run_state(self) -> None:
        self._stop_cycles_left = -1  # cycles left of the final hold (-1: not begun)
        self._action = Action.CONTROL  # the previous cycle's action
        self._exit_requested = False  # end the run once at rest
        self._completed = False  # the reference has ended
        self._started = False  # the controller has run
        self._fresh_ref = True  # the next CONTROL cycle tracks self.ref (the start, or a reset's reference)
        self._reported: set[int] = set()  # watched workers whose error went to the supervisor
        # nobody to resume a pause or reset a latched stop: lockstep, a fault drill, or ``run_unattended``
        self._unattended = self.scheduler.lockstep
        self._end_latched = self._unattended or self.drill is not None

    # ---- control of the run ------------------------------------------------------------------------
    def watch(self, worker: Watched) -> None:
        """Check ``worker.error`` every cycle; a stored exception goes to the supervisor (a fault)."""
        self.watched.append(worker)

    def run_unattended(self) -> None:
        """No operator can act on this run (no control socket, no keys): a pause (a monitor's yield) or a latched
        stop ends it, as under lockstep, instead of holding until someone resumes or resets."""
        self._unattended = self._end_latched = True

    def request_stop(self, cause: str) -> None:
        """Ask for a controlled stop: the supervisor's STOP at the next cycle, then the run ends once at rest
        and held ``hold_s``. Safe to call from a signal handler (sets attributes, queues the request)."""
        if not self._exit_requested:
            self.cause = cause
            self._exit_requested = True
            self.supervisor.request(Event.STOP, "operator", cause)

    @property
    def finished(self) -> bool:
        """True once the final hold is over, or the supervisor has ended the run."""
        return self._stop_cycles_left == 0 or self.supervisor.ended

    # ---- the cycle ---------------------------------------------------------------------------------
    def step(self, periods: int = 1) -> Verdict:
        """Run one cycle, ``periods`` control periods after the previous one. Returns the verdict.

        Cycle 0 runs at t = 0 with the reference returned by ``reference.start``; cycle k > 0 advances
        the loop time by ``periods`` × the control period (lockstep: t_k = k · period), and the reference and
        the controller's dt by one period: after a late cycle the reference goes on from where it was instead
        of leaping over the gap (a gap of the supervisor's stall limit or more is a ``stall`` fault).
        """
        clock = time.perf_counter_ns
        if self.cycle:
            self.periods += periods
            self.t = self.periods * self.period_s  # from an integer count: no drift
        dt = self.period_s  # the controller's and the reference's step: one period, whatever the gap
        sup = self.supervisor
        t0 = clock()
        state = self._read()
        t1 = clock()
        verdict = self._check(state, periods > 1)
        action = verdict.action
        t2 = clock()
        tau: FloatArray | None = None
        if action is _CONTROL:
            ref = self._control_reference(state, dt)
            t3 = clock()
            try:
                tau = self.controller.update(self.t, state, ref, dt)
            except Exception as exc:  # a failing controller is a fault, never a crash of the loop
                sup.controller_failed(exc)
                tau = None
            t4 = clock()
            cmd = sup.limit(tau, ref.q)
            if tau is not None and not cmd.brake:
                self.controller.track(cmd.values)
            action = verdict.action  # a command monitor may have switched to its reaction in this cycle
        else:  # the supervisor's stop law or torque off; the telemetry's reference is its stop pose
            ref = self._hold_ref
            np.copyto(ref.q, sup.stop_pose)
            t3 = t4 = clock()
            cmd = sup.limit(None)
        status = self.joints.write(cmd)
        sup.written(status)
        t5 = clock()
        times = t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4
        if self._sampler is None:
            self._sample(state, verdict, action, ref, tau, cmd, status, times)
        else:
            self._sampler.sample(self.cycle, self.t, state, ref, self._zeros if cmd.brake else cmd.values,
                                 self.controller.diagnostics() if action is _CONTROL else None)
        self._end_cycle(times, clock() - t5, action, ref, state)
        return verdict

    def _read(self) -> JointState:
        drill = self.drill
        if drill is None:
            return self._interaction(self.joints.read())
        drill.tick(self.cycle, self.t, self.supervisor)
        return self._interaction(drill.sensor(self.joints.read()))

    def _interaction(self, state: JointState) -> JointState:
        """``state`` with ``tau_interaction`` filled where the driver left it None: the observer's estimate over the
        time since the last state, under the torque applied in between (``state.tau``), or NaN."""
        if state.tau_interaction is None:
            obs = self.observer
            if obs is None:
                state.tau_interaction = self._nan
            else:
                dt = (state.stamp_ns - self._observed_ns) * 1e-9
                # the observer's own array, rewritten at the next read as the state is (hal.types.JointState)
                state.tau_interaction = obs.update(state.q, state.dq, state.tau, dt)
                self._observed_ns = state.stamp_ns
        return state

    def _check(self, state: JointState, skipped: bool) -> Verdict:
        """Watched errors to the supervisor, its check, then the run states (``_follow``)."""
        late = (self.drill is not None and self.drill.late()) or skipped  # the drill's slow cycle runs every time
        for w in self.watched:
            if w.error is not None and id(w) not in self._reported:
                self._reported.add(id(w))
                self.supervisor.background.store(type(w).__name__, w.error)
        verdict = self.supervisor.check(self.cycle, state, overrun=late)
        self._follow(state, verdict)
        return verdict

    def _control_reference(self, state: JointState, dt: float) -> Reference:
        """This CONTROL cycle's reference: the catch-up move while it lasts, else the source's next one
        (which first ``observe``s the state: an interaction mode shapes it with ``state.tau_interaction``). A
        reference that has ended tells the supervisor (``complete``) once."""
        if self._catchup.done:
            if self._fresh_ref:
                ref = self.ref
            else:
                self.reference.observe(state)
                ref = self.reference.next(dt)
            self._control_ref = ref
        else:  # back onto the frozen reference first
            ref = self._catchup.next(dt)
        self._fresh_ref = False
        self._started = True
        if not self._exit_requested and self.reference.done:
            self._completed = self._exit_requested = True
            self.supervisor.complete()
        return ref

    def _end_cycle(self, times: tuple[int, int, int, int, int], telemetry_ns: int, action: Action, ref: Reference,
                   state: JointState) -> None:
        """The cycle's bookkeeping, in no phase: the real-time compute time (wake-up to ``record``) includes
        it, the lockstep one (the phases' sum) does not."""
        ph = self._phase_ns
        ph[0], ph[1], ph[2], ph[3], ph[4] = times
        ph[5] = self._telemetry_ns = telemetry_ns
        self._action = action
        self.ref = ref
        self.state = state
        self.cycle += 1
        if self._stop_cycles_left > 0:
            self._stop_cycles_left -= 1

    def _follow(self, state: JointState, verdict: Verdict) -> None:
        """Drive the run states around the reference: start, resume, end. See docs/control-loop.md.

        Real-time safe except on the (rare) cycles that fire an event or plan a move back onto the reference.
        """
        sup = self.supervisor
        s = sup.state
        # a pause nobody can resume (lockstep's simulated time, or no operator input) ends the run as a latched
        # stop does
        unattended_pause = s is _PAUSED and self._unattended
        if s not in _END_STATES and not unattended_pause:
            if self._stop_cycles_left > 0:  # not at rest any more: the final hold starts over
                self._stop_cycles_left = -1
            if self._exit_requested and verdict.entered and (s is _RUNNING or s is _ARMING):
                sup.fire(Event.STOP, "runtime", f"the run is ending ({self.cause or 'session complete'})")
                s = sup.state
        if s is _HOLD and not self._started and not self._exit_requested:
            sup.fire(Event.START, "runtime", "session start")
            s = sup.state
        if verdict.action is _CONTROL and self._action is not _CONTROL:
            self._enter_control(state)
        if self._stop_cycles_left < 0 and sup.settled and (
            (self._exit_requested and s in _AT_REST)
            or ((s in LATCHED or s is _SAFE_OFF) and (self._exit_requested or self._end_latched))
            or unattended_pause
        ):
            self._stop_cycles_left = max(1, round(self.hold_s / self.period_s))

    def _enter_control(self, state: JointState) -> None:
        """Back to CONTROL: after the first start, a catch-up move from where the arm is onto the frozen
        reference (or, if Ruckig refuses it, the reference started over from here); the controller is reset
        (its integrators saw none of the stop)."""
        if self._started:
            if self._catchup.begin(state.q, state.dq, self._control_ref):
                self.ref = self._catchup.next(0.0)
            else:
                try:
                    self.ref = self.reference.start(state.q, state.dq)
                except HalError as exc:  # no move from here either: held where it is, not a crash
                    self.supervisor.fire(Event.STOP, "runtime", f"cannot resume the session from here: {exc}")
                    return
        self.controller.reset(state, self.ref)
        self._fresh_ref = True

    def _sample(
        self, state: JointState, verdict: Verdict, action: Action, ref: Reference, tau: FloatArray | None,
        cmd: JointCommand, status: WriteStatus, times: tuple[int, int, int, int, int],
    ) -> None:
        """This cycle's telemetry row (``RowWriter``); ``time.telemetry`` is the previous cycle's. The tracking
        errors e, de are left to the ring's readers. Real-time safe."""
        written = self._zeros if cmd.brake else cmd.values
        tau_int = self._nan if state.tau_interaction is None else state.tau_interaction
        mode_torque = self.reference.mode_torque
        block = (state.q, state.dq, state.ddq, ref.q, ref.dq, ref.ddq, ref.dddq, self._no_errors,
                 written if tau is None else tau, written, self.supervisor.torque_limit, state.tau,
                 tau_int, self._nan if mode_torque is None else mode_torque, state.status)
        read, safety, reference, control, write = times
        sched = self.scheduler
        self._write_row(
            block, self.controller.diagnostics() if action is _CONTROL else None,
            self.cycle, self.t, state.stamp_ns * 1e-9, _RUN_STATE_CODE(verdict.run_state, -1.0),
            _ACTION_ORDER.index(action), _WRITE_ORDER.index(status), *self.reference.progress,
            sched.stats.overruns, sched.lateness_s, read * 1e-9, safety * 1e-9, reference * 1e-9, control * 1e-9,
            write * 1e-9, self._telemetry_ns * 1e-9,
        )
        self._pushed()

    @property
    def totals(self) -> RunTotals:
        """The run totals up to the last cycle (read it from the loop's thread or after the run)."""
        return self._totals.totals

    # ---- running -----------------------------------------------------------------------------------
    def run(
        self,
        *,
        max_cycles: int | None = None,
        on_cycle: Callable[[ControlLoop], None] | None = None,
        every: int = 100,
    ) -> str:
        """Activate the joints, arm the supervisor if idle, start the scheduler and cycle until ``finished``
        (or ``max_cycles``).

        The scheduler is stopped on the way out (``Scheduler.stop``). ``on_cycle(loop)`` is called every
        ``every`` cycles, outside the timed phases (it must be quick). Returns how the run ended
        (``supervisor.finish``: ``"completed"``, ``"stopped: <cause>"``, ...) or ``"max_cycles"``. The
        joints are left active; the caller shuts them down.
        """
        # start-up objects move out of the collector's generations, so its passes in the cycle stay short
        # (before activating: once the brakes are released the first command must follow at once); the full
        # collection first only where deadlines count: in lockstep it would cost a research run ~20 ms
        if not self.scheduler.lockstep:
            gc.collect()
        gc.freeze()
        if self.joints.lifecycle is Lifecycle.INACTIVE:
            self.joints.activate()
        if self.supervisor.state is RunState.IDLE:
            self.supervisor.fire(Event.ARM, "runtime", "session start")
        sched = self.scheduler
        sched.start()
        wait, step, record, ph = sched.wait, self.step, sched.record, self._phase_ns
        try:
            while not self.finished:
                if max_cycles is not None and self.cycle >= max_cycles:
                    return "max_cycles"
                step(wait())
                record(ph)
                if on_cycle is not None and self.cycle % every == 0:
                    on_cycle(self)
        finally:
            sched.stop()
            gc.unfreeze()
        return self.supervisor.finish(self._completed, self.cause)

    def summary(self, joint_names: Sequence[str] | None = None) -> dict[str, Any]:
        """End-of-run figures (JSON-ready): duration, cycles, RMS / peak error and peak torque per joint,
        the scheduler's statistics and the supervisor's report."""
        names = list(joint_names or self.joints.joint_names)
        tot = self.totals
        return {
            "duration_s": self.t,
            "cycles": tot.cycles,
            "control_cycles": tot.control_cycles,
            "rms_error_rad": dict(zip(names, tot.rms_e.tolist(), strict=True)),
            "peak_error_rad": dict(zip(names, tot.peak_e.tolist(), strict=True)),
            "peak_torque_nm": dict(zip(names, tot.peak_tau.tolist(), strict=True)),
            "telemetry_rows": self.ring.written,
            "scheduler": self.scheduler.stats.summary(),
            **self.supervisor.report(),
        }
