"""The supervised control loop: joints, safety supervisor, reference, controller and telemetry, per cycle.

One cycle (``ControlLoop.step``), in DESIGN.md's order (the protocol is in ``safety.verdict``)::

    state   = joints.read()                                        phase "read"
    verdict = supervisor.check(cycle, state, overrun=skipped)      phase "safety"
    CONTROL:      ref = reference.next(dt)                         phase "reference"
                  tau = controller.update(t, state, ref, dt)       phase "control"
                  cmd = supervisor.limit(tau, ref.q)               phase "write" (with the write)
                  controller.track(cmd.values)                     if it has one (anti-windup)
    STOP / TORQUE_OFF (the supervisor's):
                  cmd = supervisor.limit(None)                     its stop law or brakes, its limiter
    local stop (see below, while the supervisor says CONTROL):
                  ref = stop_reference(state); tau = stop_law(state, ref); cmd = supervisor.limit(tau, ref.q)
    joints.write(cmd)
    ring.begin(); fill ring.buffer[slot]; ring.publish()            phase "telemetry" (the row, in place)
    phase times, the last state and reference kept                 (in no phase)

The safety hook is any object with the ``safety.verdict.Supervisor`` protocol (``check``, ``limit``,
``controller_failed``). ``exort run`` passes the ``safety.supervisor.SafetySupervisor``; research
simulation may pass a ``PassThroughSupervisor`` (always CONTROL, peak-torque clamp, NaN -> torque off).

With a ``SafetySupervisor`` the loop also drives its run states: ``run`` fires ARM (ARMING -> HOLD after
the start-up checks), then START once in HOLD; the reference is (re)planned from the measured state
whenever RUNNING is entered again (``verdict.entered``: after a pause or a re-arm) the loop first plays
an ``exort.loop.resume.CatchUp`` move from the measured state onto the reference's frozen state (patient
limits), then the reference continues where it was; a finished reference fires STOP (category 2: at rest,
held) and the run ends in HOLD; ``request_stop`` (Ctrl-C, SIGTERM) queues STOP and the run ends once
at rest; a stored exception of a watched worker goes to the supervisor's ``BackgroundFaults`` before
the check (a fault, reacted to in the first cycle that sees it). A latched ESTOP / FAULT waits for an
operator reset under the real-time policy; under lockstep (nobody to reset it) and in a fault drill the
run ends once the stop is settled. ``hold_s`` is held at the end.
A fault drill (``exort.operator_io.drills.FaultDrill``) hooks in at ``tick`` / ``sensor`` / ``late``.

A controller that raises is reported with ``supervisor.controller_failed(exc)`` and ``limit(None)`` is
written in the same cycle; the loop never crashes on it. On the way back to CONTROL after any stop,
the controller is ``reset`` (its integrators saw none of the stop).

Local stop causes: ``request_stop(cause)`` (Ctrl-C in ``exort run``) and a stored exception of a
watched background worker (the record writer's child process, the Rerun writer's: anything with an ``error``
attribute). While the
supervisor says CONTROL they switch the loop to the local hold law (``stop_reference`` / ``stop_law``:
the last reference position, at rest, held with gravity compensation and PD); after ``hold_s`` the run
ends. A supervisor's STOP or TORQUE_OFF always wins over them. (With a SafetySupervisor they are its
STOP request and background faults instead, as above.)

Real-time: ``step`` allocates only small numpy temporaries (the state, e, τ), does no I/O and raises
nothing for bad values: a NaN torque becomes torque off (``PassThroughSupervisor.limit``, and
``JointInterface.write`` refuses it anyway). Telemetry and the run totals go into preallocated arrays.
"""

from __future__ import annotations

import gc
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from exort.controllers.base import Controller
from exort.loop.resume import CatchUp
from exort.loop.scheduler import Scheduler
from exort.model import RobotModel
from exort.telemetry.ring import ACTIONS, PHASES, RUN_STATE_CODES, WRITE_STATUSES, Ring, loop_layout
from exort.trajectory.reference import Reference, ReferenceSource
from hal.errors import ExortError
from hal.interface import JointInterface, Lifecycle
from hal.types import FloatArray, JointCommand, JointState, WriteStatus
from safety.state import LATCHED, Event, RunState
from safety.supervisor import SafetySupervisor
from safety.verdict import Action, Supervisor, Verdict

#: the run states a run may end in (at rest: held, braked, or latched); a tuple, for ``in`` by identity
_END_STATES = (RunState.HOLD, RunState.SAFE_OFF, RunState.IDLE, RunState.FAULT, RunState.ESTOP)

#: the members in code order (ACTIONS, WRITE_STATUSES): ``tuple.index`` finds a member by identity in C, where a
#: dict keyed by members would call Enum.__hash__ (Python) every cycle
_ACTION_ORDER = tuple(sorted(Action, key=lambda a: ACTIONS.index(a.value)))
_CONTROL_CODE = float(ACTIONS.index(Action.CONTROL.value))  # the action channel's value in CONTROL cycles
#: the scalar channels of loop_layout before the phase times, in order
_SCALARS = ("cycle", "t", "stamp", "run_state", "action", "write_status", "exercise", "repetition", "segment",
            "overruns", "lateness")
#: the per-joint channels of loop_layout, in order
_JOINT_BLOCK = ("q", "dq", "ddq", "q_d", "dq_d", "ddq_d", "dddq_d", "e", "de", "tau_ctrl", "tau", "tau_limit",
                "tau_meas", "status")
_WRITE_ORDER = tuple(sorted(WriteStatus, key=lambda w: WRITE_STATUSES.index(w.value)))
_RUN_STATE_CODE = RUN_STATE_CODES.get  # ring.run_state_code without its Python call
#: cycles between two folds of the telemetry rows into the run totals (ControlLoop._fold)
FOLD_ROWS = 256


class Watched(Protocol):
    """A background worker whose stored exception the loop checks every cycle."""

    error: BaseException | None


class Drill(Protocol):
    """Fault-injection hooks (``exort.operator_io.drills.FaultDrill``); each is called once per cycle."""

    def tick(self, cycle: int, t: float, supervisor: SafetySupervisor) -> None: ...

    def sensor(self, state: JointState) -> JointState: ...

    def late(self) -> bool: ...


@dataclass
class RunTotals:
    """Accumulated over a run from the telemetry rows, in batches (``ControlLoop`` folds the ring's newest
    rows every ``FOLD_ROWS`` cycles and whenever ``loop.totals`` is read), not in the cycle.

    Tracking error statistics count CONTROL cycles only; torque peaks count every cycle.
    """

    n: int
    cycles: int = 0
    control_cycles: int = 0
    sum_e2: FloatArray = field(init=False)
    peak_e: FloatArray = field(init=False)
    peak_tau: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        self.sum_e2 = np.zeros(self.n)
        self.peak_e = np.zeros(self.n)
        self.peak_tau = np.zeros(self.n)

    def add(self, control: NDArray[np.bool_], e: FloatArray, written: FloatArray) -> None:
        """Accumulate k cycles: ``control`` (k,) marks the CONTROL cycles, ``e`` (k, n) is the tracking error
        q − q_d [rad] and ``written`` (k, n) the torque written [N·m] of each cycle.

        The squares are summed cycle after cycle in order (``cumsum``, not a pairwise sum), so the totals are
        bit for bit those of adding one cycle at a time. Allocates (k, n) temporaries: not for every cycle.
        """
        k = control.shape[0]
        if k == 0:
            return
        self.cycles += k
        ec = e[control]
        if ec.shape[0]:
            self.control_cycles += ec.shape[0]
            self.sum_e2 = np.cumsum(np.vstack((self.sum_e2, ec * ec)), axis=0)[-1]
            np.maximum(self.peak_e, np.abs(ec).max(axis=0), out=self.peak_e)
        np.maximum(self.peak_tau, np.abs(written).max(axis=0), out=self.peak_tau)

    @property
    def rms_e(self) -> FloatArray:
        """RMS tracking error per joint over CONTROL cycles [rad]."""
        return np.sqrt(self.sum_e2 / max(self.control_cycles, 1))


@dataclass
class HoldGains:
    """PD gains of the hold law, per joint: kp [N·m/rad], kd [N·m·s/rad].

    ``for_pose`` sets them from the diagonal of M(q) for a critically damped joint at ``omega`` [rad/s].
    """

    kp: FloatArray
    kd: FloatArray

    @classmethod
    def for_pose(cls, robot: RobotModel, q: FloatArray, omega: float = 20.0) -> HoldGains:
        m = np.diag(robot.mass_matrix(q))
        return cls(m * omega**2, 2.0 * m * omega)


class ControlLoop:
    """The cycle of the module docstring, paced by a ``Scheduler``.

    Args:
        joints: the joint interface, configured (INACTIVE) or active; ``run`` activates it.
        controller: the control law (``reset`` is called here with the initial state).
        reference: the reference source (``start`` is called here with the measured state). If it has
            integer attributes ``exercise``, ``repetition`` and ``segment`` they go into telemetry.
        supervisor: the safety hook (``safety.verdict.Supervisor``).
        robot: the nominal model (gravity compensation of the hold law).
        scheduler: the pacing policy; its period is the control period.
        ring_capacity: rows of the telemetry ring [rows].
        hold_s: how long a requested stop holds before the run ends [s].
        torque_limit: per-joint clamp recorded in the ``tau_limit`` channel (default: the
            supervisor's ``torque_peak`` if it has one, else the robot's peak torque) [N·m].
        drill: fault-injection hooks (needs a ``SafetySupervisor``), or None.

    Attributes:
        ring: the telemetry ring; consumers call ``ring.reader(name)`` before ``run``.
        totals: ``RunTotals`` of the run so far.
        cause: why the run stopped or is stopping ("" while running normally).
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
        torque_limit: FloatArray | None = None,
        drill: Drill | None = None,
    ) -> None:
        if joints.lifecycle not in (Lifecycle.INACTIVE, Lifecycle.ACTIVE):
            raise ValueError(f"joints must be configured before building the loop; they are {joints.lifecycle.value}")
        self.joints = joints
        self.controller = controller
        self._track = getattr(controller, "track", None)  # optional: anti-windup by tracking (base.py)
        self.reference = reference
        self.supervisor = supervisor
        self.robot = robot
        self.scheduler = scheduler
        self.n = joints.n
        self.period_s = scheduler.period_ns / 1e9
        self.hold_s = hold_s
        self.watched: list[Watched] = []
        self.cycle = 0
        self.periods = 0
        self.t = 0.0
        self.cause = ""
        self._totals = RunTotals(self.n)
        self._folded = 0  # ring rows already in the totals
        self._stop_requested = False
        self._stop_cycles_left = -1
        self._action = Action.CONTROL
        self._zeros = np.zeros(self.n)
        self._phase_ns = np.zeros(len(PHASES), dtype=np.int64)
        self._telemetry_ns = 0  # the telemetry phase of the previous cycle [ns], for this cycle's row
        self._has_progress = all(hasattr(reference, a) for a in ("exercise", "repetition", "segment"))
        self.safety = supervisor if isinstance(supervisor, SafetySupervisor) else None
        if drill is not None and self.safety is None:
            raise ValueError("fault drills need the SafetySupervisor")
        self.drill = drill
        self._exit_requested = False  # SafetySupervisor: end the run once at rest
        self._completed = False
        self._started = False
        self._fresh_ref = False
        self._reported: set[int] = set()  # watched workers whose error went to the supervisor
        patient = getattr(getattr(reference, "session", None), "patient", None)
        lim = getattr(patient, "limits", None)
        self._catchup = CatchUp(self.n, *(
            (lim.velocity, lim.acceleration, lim.jerk) if lim is not None
            else (0.3 * robot.velocity_limit, np.full(self.n, 2.0), np.full(self.n, 20.0))
        ))

        state = joints.read()
        self.ref = reference.start(state.q, state.dq)
        self._control_ref = self.ref  # the last reference the controller tracked (frozen while stopped)
        controller.reset(state, self.ref)
        self.state = state
        self._hold_ref = Reference.hold(self.ref.q)
        self._hold_gains = HoldGains.for_pose(robot, self.ref.q)

        limit = torque_limit if torque_limit is not None else getattr(supervisor, "torque_peak", robot.torque_peak)
        diag = {k: int(np.size(v)) for k, v in controller.diagnostics().items()}
        self.layout = loop_layout(joints.joint_names, diag)
        self.ring = Ring(self.layout, ring_capacity)
        lay = self.layout
        self._limit = np.broadcast_to(np.asarray(limit, dtype=float), (self.n,)).copy()
        # a supervisor with a live ``torque_limit`` (i²t fold-back) is read every cycle
        self._limit_source: Any = supervisor if hasattr(type(supervisor), "torque_limit") else None
        # The loop writes its row straight into the ring's next slot (Ring.begin / publish), in two blocks: the
        # scalars and the phase times (one struct.pack_into of native float64s into the slot's bytes: cheaper
        # than numpy's conversion of Python numbers), then the per-joint channels and the diagnostics, which
        # loop_layout keeps contiguous in _JOINT_BLOCK order (one concatenate).
        self._pack_head = struct.Struct(f"={len(_SCALARS) + len(PHASES)}d").pack_into
        self._ring_bytes = self.ring.buffer.data.cast("B")
        self._row_nbytes = lay.width * self.ring.buffer.itemsize
        first, last = lay.channel(_JOINT_BLOCK[0]), lay.channel(_JOINT_BLOCK[-1])
        offsets = [lay.channel(c).offset for c in _JOINT_BLOCK]
        head = [lay.channel(c).offset for c in (*_SCALARS, *(f"time.{p}" for p in PHASES))]
        if offsets != list(range(first.offset, last.offset + 1, self.n)) or head != list(range(first.offset)):
            raise RuntimeError("loop_layout and ControlLoop disagree on the channel order")
        self._first_joint = first.offset
        self._joint_block = slice(first.offset, last.offset + self.n)
        self._diag_slices = [(k, lay.slice(f"diag.{k}")) for k in diag]
        # the diagnostics follow the joint block to the end of the row: while the controller returns the same
        # keys in the same order (1-D arrays), one concatenate fills both
        self._diag_keys = tuple(diag)
        self._diag_fast = bool(diag) and all(np.ndim(v) == 1 for v in controller.diagnostics().values())
        if diag and (lay.channel(f"diag.{self._diag_keys[0]}").offset != last.offset + self.n
                     or lay.width != last.offset + self.n + sum(diag.values())):
            raise RuntimeError("loop_layout and ControlLoop disagree on the diagnostics' place")
        self._lay_cols = (lay.channel("action").offset, lay.slice("q"), lay.slice("q_d"), lay.slice("tau"))
        self._fold_rows = min(FOLD_ROWS, self.ring.capacity)

    # ---- control of the run ------------------------------------------------------------------------
    def watch(self, worker: Watched) -> None:
        """Check ``worker.error`` every cycle; a stored exception stops the run (hold, then end)."""
        self.watched.append(worker)

    def request_stop(self, cause: str) -> None:
        """Ask for a controlled stop: STOP from the next cycle, hold ``hold_s``, then end the run.

        Safe to call from a signal handler (sets attributes; with a SafetySupervisor also queues its STOP
        request, which the loop applies at the next cycle: category 2 by default, then the run ends).
        """
        if self.safety is not None:
            if not self._exit_requested:
                self.cause = cause
                self._exit_requested = True
                self.safety.request(Event.STOP, "operator", cause)
            return
        if not self._stop_requested:
            self.cause = cause
            self._stop_requested = True

    @property
    def finished(self) -> bool:
        """True once the reference is done (normal end) or a requested stop has held for ``hold_s``."""
        if self.safety is not None:
            return self._stop_cycles_left == 0
        if self._stop_requested:
            return self._stop_cycles_left == 0
        return self.reference.done

    # ---- the cycle ---------------------------------------------------------------------------------
    def step(self, periods: int = 1) -> Verdict:
        """Run one cycle, ``periods`` control periods after the previous one. Returns the verdict.

        Cycle 0 runs at t = 0 with the reference returned by ``reference.start``; cycle k > 0 advances
        the loop time and the reference by ``periods`` × the control period, so the reference of a cycle
        is for the instant its state was measured (lockstep: t_k = k · period).
        """
        clock = time.perf_counter_ns
        ph = self._phase_ns
        first = self.cycle == 0
        dt = periods * self.period_s
        if not first:
            self.periods += periods
            self.t = self.periods * self.period_s  # from an integer count: no drift
        t0 = clock()
        drill, safety = self.drill, self.safety
        if drill is not None and safety is not None:
            drill.tick(self.cycle, self.t, safety)
        state = self.joints.read()
        if drill is not None:
            state = drill.sensor(state)
        t1 = clock()
        late = (drill is not None and drill.late()) or periods > 1  # the drill's slow cycle runs every time
        if safety is not None:
            self._forward_errors(safety)
        verdict = self.supervisor.check(self.cycle, state, overrun=late)
        if safety is not None:
            self._follow(safety, state)
            local_stop = False
        else:
            local_stop = verdict.action is Action.CONTROL and self._local_stop()
        action = verdict.action
        t2 = clock()
        tau: FloatArray | None
        if local_stop:  # our hold law, through the supervisor's limiter
            action = Action.STOP
            ref = self.stop_reference(state)
            t3 = clock()
            tau = self.stop_law(state, ref)
            t4 = clock()
            cmd = self.supervisor.limit(tau, ref.q)
        elif action is Action.CONTROL:
            if self._action is not Action.CONTROL and safety is None:
                self.controller.reset(state, self.ref)
            if self._catchup.done:
                ref = self.ref if first or self._fresh_ref else self.reference.next(dt)
                self._control_ref = ref
            else:  # back onto the frozen reference first
                ref = self._catchup.next(dt)
            self._fresh_ref = False
            t3 = clock()
            try:
                tau = self.controller.update(self.t, state, ref, dt)
            except Exception as exc:  # a failing controller is a fault, never a crash of the loop
                self.supervisor.controller_failed(exc)
                tau = None
            t4 = clock()
            cmd = self.supervisor.limit(tau, ref.q)
            if tau is not None and not cmd.brake and self._track is not None:
                self._track(cmd.values)
            action = verdict.action  # a command monitor may have switched to its reaction in this cycle
        else:  # the supervisor's stop or torque off: its stop law (or brakes), its limiter
            ref = self.stop_reference(state)
            t3 = clock()
            tau = None
            t4 = clock()
            cmd = self.supervisor.limit(None)
        status = self.joints.write(cmd)
        t5 = clock()
        times = t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4
        self._sample(state, verdict, action, ref, tau, cmd, status, times)
        t6 = clock()
        # the cycle's bookkeeping, in no phase: the real-time compute time (wake-up to ``record``) includes it,
        # the lockstep one (the phases' sum) does not
        ph[0], ph[1], ph[2], ph[3], ph[4] = times
        ph[5] = self._telemetry_ns = t6 - t5
        self._action = action
        self.ref = ref
        self.state = state
        self.cycle += 1
        if self._stop_cycles_left > 0:
            self._stop_cycles_left -= 1
        return verdict

    def _follow(self, safety: SafetySupervisor, state: JointState) -> None:
        """Drive the run states around the session (SafetySupervisor only): start, re-plan, end.

        Real-time safe except on the (rare) cycles that fire an event or re-plan the reference. A state that
        leaves the end states during the final ``hold_s`` (a resume, a re-arm) ends that countdown: the run is
        not at rest any more. With an exit requested, a resume or re-arm is stopped again (category 2) in the
        cycle it is entered, and the countdown starts over once that stop is settled.
        """
        s = safety.state
        if s not in _END_STATES:
            if self._stop_cycles_left > 0:
                self._stop_cycles_left = -1
            if self._exit_requested and safety.verdict.entered and (s is RunState.RUNNING or s is RunState.ARMING):
                safety.fire(Event.STOP, "runtime", f"the run is ending ({self.cause or 'session complete'})")
                s = safety.state
        if s is RunState.HOLD and not self._started and not self._exit_requested:
            safety.fire(Event.START, "runtime", "session start")
            s = safety.state
        if safety.verdict.entered and s is RunState.RUNNING:
            if self._started:  # back from a pause or a re-arm: from where the arm is now onto the reference
                if self._catchup.begin(state.q, state.dq, self._control_ref):
                    self.ref = self._catchup.next(0.0)
                else:  # Ruckig refused: start the session over from here
                    try:
                        self.ref = self.reference.start(state.q, state.dq)
                    except ExortError as exc:  # no move from here either: held where it is, not a crash
                        safety.fire(Event.STOP, "runtime", f"cannot resume the session from here: {exc}")
                        return
            self._started = True
            self.controller.reset(state, self.ref)
            self._fresh_ref = True
        if s is RunState.RUNNING and self.reference.done and not self._exit_requested:
            self._completed = True
            self._exit_requested = True
            safety.fire(Event.STOP, "runtime", "session complete")
            s = safety.state
        if self._stop_cycles_left < 0 and safety.settled and (
            (self._exit_requested and s in (RunState.HOLD, RunState.SAFE_OFF, RunState.IDLE))
            or ((s in LATCHED or s is RunState.SAFE_OFF)
                and (self._exit_requested or self.scheduler.lockstep or self.drill is not None))
        ):
            self._stop_cycles_left = max(1, round(self.hold_s / self.period_s))

    def _forward_errors(self, safety: SafetySupervisor) -> None:
        """Hand a watched worker's stored exception to the supervisor's ``BackgroundFaults`` (once per
        worker), before its check, so that the cycle that first sees it writes the reaction. Real-time safe."""
        for w in self.watched:
            if w.error is not None and id(w) not in self._reported:
                self._reported.add(id(w))
                safety.background.store(type(w).__name__, w.error)

    def _local_stop(self) -> bool:
        """True while a local stop cause holds (stop request, stored background exception)."""
        if not self._stop_requested:
            for w in self.watched:
                if w.error is not None:
                    self.request_stop(f"background worker failed: {w.error!r}")
                    break
        if not self._stop_requested:
            return False
        if self._stop_cycles_left < 0:
            self._stop_cycles_left = max(1, round(self.hold_s / self.period_s))
        return True

    def stop_reference(self, state: JointState) -> Reference:
        """The reference while not in CONTROL: the last control reference's position, at rest.

        On leaving CONTROL it also sets the hold gains for that pose. (The supervisor's own stop law
        decelerates with Ruckig first; this local one holds at once.) With a SafetySupervisor it is the
        stop law's stop pose, for telemetry, copied in every cycle: it follows a stop that began inside
        ``limit`` (a command monitor's reaction in a CONTROL cycle) and a hold re-anchored by a push.
        """
        if self.safety is not None:
            pose = getattr(self.safety.stop_law, "stop_pose", None)
            if pose is not None:
                np.copyto(self._hold_ref.q, pose)
            return self._hold_ref
        if self._action is Action.CONTROL:
            self._hold_ref = Reference.hold(self.ref.q)
            self._hold_gains = HoldGains.for_pose(self.robot, self.ref.q)
        return self._hold_ref

    def stop_law(self, state: JointState, ref: Reference) -> FloatArray:
        """The local hold law [N·m]: gravity compensation plus PD towards ``ref``.

        τ = g(q) − k_p (q − q_ref) − k_d q̇, with ``HoldGains.for_pose``. Real-time safe (one RNEA
        gravity pass).
        """
        g = self._hold_gains
        return self.robot.gravity(state.q) - g.kp * (state.q - ref.q) - g.kd * state.dq

    def _sample(
        self, state: JointState, verdict: Verdict, action: Action, ref: Reference, tau: FloatArray | None,
        cmd: JointCommand, status: WriteStatus, times: tuple[int, int, int, int, int],
    ) -> None:
        """Write this cycle's row into the ring's next slot: the loop's only telemetry work.

        ``times``: the read, safety, reference, control and write phases of this cycle [ns]; the row's
        ``time.telemetry`` is the previous cycle's. Two calls fill the slot in place (``Ring.begin`` /
        ``publish``, no staging copy): ``struct.pack_into`` the scalars and the phase times, then one
        ``concatenate`` every per-joint channel and the controller's diagnostics. The tracking errors e and de
        are left to the ring's readers, and every ``FOLD_ROWS`` cycles the newest rows are folded into the run
        totals (``_fold``). Real-time safe: no array is allocated (only the slot's view and the tuple of sources).
        """
        r: Any = self.reference
        progress = (r.exercise, r.repetition, r.segment) if self._has_progress else (-1, -1, -1)
        read, safety, reference, control, write = times
        ring = self.ring
        slot = ring.begin()
        self._pack_head(
            self._ring_bytes, slot * self._row_nbytes, self.cycle, self.t, state.stamp_ns * 1e-9,
            _RUN_STATE_CODE(verdict.run_state, -1.0), _ACTION_ORDER.index(action), _WRITE_ORDER.index(status),
            *progress, self.scheduler.stats.overruns, self.scheduler.lateness_s, read * 1e-9, safety * 1e-9,
            reference * 1e-9, control * 1e-9, write * 1e-9, self._telemetry_ns * 1e-9,
        )
        written = self._zeros if cmd.brake else cmd.values
        limit = self._limit if self._limit_source is None else self._limit_source.torque_limit
        zeros = self._zeros  # e and de: the ring's readers compute them (SampleLayout.differences)
        block = (state.q, state.dq, state.ddq, ref.q, ref.dq, ref.ddq, ref.dddq, zeros, zeros,
                 written if tau is None else tau, written, limit, state.tau, state.status)
        if not self._diag_slices:
            np.concatenate(block, out=ring.buffer[slot, self._joint_block], casting="unsafe")
        else:
            diag = self.controller.diagnostics() if action is Action.CONTROL else {}
            if self._diag_fast and tuple(diag) == self._diag_keys:
                np.concatenate((*block, *diag.values()), out=ring.buffer[slot, self._first_joint:], casting="unsafe")
            else:  # other keys, or not in CONTROL (NaN)
                row = ring.buffer[slot]
                np.concatenate(block, out=row[self._joint_block], casting="unsafe")
                for key, columns in self._diag_slices:
                    value = diag.get(key)
                    row[columns] = value if value is not None else np.nan
        ring.publish()
        if ring.written - self._folded >= self._fold_rows:
            self._fold()

    def _fold(self) -> None:
        """Add the ring rows pushed since the last fold to the run totals (the ring holds them: at most
        ``FOLD_ROWS`` <= capacity). Real-time: a few (FOLD_ROWS, n) temporaries once per ``FOLD_ROWS`` cycles."""
        ring, (action, q, q_d, tau) = self.ring, self._lay_cols
        cap, begin, end = ring.capacity, self._folded, ring.written
        while begin < end:  # at most two contiguous pieces (the ring wraps)
            start = begin % cap
            rows = ring.buffer[start: start + min(end - begin, cap - start)]
            self._totals.add(rows[:, action] == _CONTROL_CODE, rows[:, q] - rows[:, q_d], rows[:, tau])
            begin += rows.shape[0]
        self._folded = end

    @property
    def totals(self) -> RunTotals:
        """The run totals up to the last cycle (folds the newest rows first; read it from the loop's thread
        or after the run)."""
        self._fold()
        return self._totals

    # ---- running -----------------------------------------------------------------------------------
    def run(
        self,
        *,
        max_cycles: int | None = None,
        on_cycle: Callable[[ControlLoop], None] | None = None,
        every: int = 100,
    ) -> str:
        """Activate the joints, start the scheduler and cycle until ``finished`` (or ``max_cycles``).

        The scheduler is stopped on the way out (``Scheduler.stop``: the thread's own policy and CPUs again).
        ``on_cycle(loop)`` is called every ``every`` cycles, outside the timed phases (the live display;
        it must be quick). Returns how the run ended: ``"completed"``, ``"stopped: <cause>"`` or
        ``"max_cycles"``. The joints are left active (holding); the caller shuts them down.
        """
        # start-up objects move out of the collector's generations, so its passes in the cycle stay short
        # (before activating: once the brakes are released the first command must follow at once)
        gc.collect()
        gc.freeze()
        if self.joints.lifecycle is Lifecycle.INACTIVE:
            self.joints.activate()
        if self.safety is not None and self.safety.state is RunState.IDLE:
            self.safety.fire(Event.ARM, "runtime", "session start")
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
        if self.safety is not None:
            return self._safety_outcome(self.safety)
        return f"stopped: {self.cause}" if self._stop_requested else "completed"

    def _safety_outcome(self, safety: SafetySupervisor) -> str:
        """How a supervised run ended; from HOLD the joints are then disabled (SAFE_OFF, brakes)."""
        s = safety.state
        if s in LATCHED:
            return f"{s.value.lower()}: {'; '.join(safety.machine.causes)}"
        if s is RunState.HOLD:
            safety.fire(Event.DISABLE, "runtime", "end of run")
        if self._completed:
            return "completed"
        return f"stopped: {self.cause}" if self.cause else f"stopped in {s.value}"

    def summary(self, joint_names: Sequence[str] | None = None) -> dict[str, Any]:
        """End-of-run figures (JSON-ready): duration, cycles, RMS / peak error and peak torque per joint,
        and the scheduler's statistics."""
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
            **({"safety": self.safety_summary(self.safety)} if self.safety is not None else {}),
        }

    @staticmethod
    def safety_summary(safety: SafetySupervisor) -> dict[str, Any]:
        """The supervisor's final state, latched causes and its whole event log (JSON-ready)."""
        return {
            "final_state": str(safety.state),
            "latched_causes": list(safety.machine.causes),
            "persisting": safety.persisting(),
            "events": safety.log.dicts(),
        }
