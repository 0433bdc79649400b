"""The limit monitors and watchdogs, checked every cycle.

Two checks per cycle, both vectorised over the joints (each cause's condition and default reaction:
``docs/safety.md``, Monitors):

- ``check_state(state, overrun)`` on the measured state: non-finite q/q̇; the mechanical limits; the
  patient's range of motion (+ soft margin: on leaving it, moving further out, or ``ROM_RATCHET`` beyond the
  furthest excursion of its last trip); over-speed; drive flags (DRIVE_FAULT, COMM_LOST; NOT_ENABLED or
  BRAKE_ENGAGED while ``expect_powered``; NOT_FOLLOWING, a cause of its own); a stale state or a frozen
  sensor for ``stale_cycles`` cycles in a row; ``overrun_streak`` late cycles in a row; a stall (a late
  cycle whose state comes ``stall_periods`` periods or more after the last one's); an exception stored by
  a background thread (``BackgroundFaults``).
- ``check_command(cycle, tau, q, q_ref)`` on the controller's torque before it is limited: non-finite;
  |τ| ≥ peak for ``saturation_cycles`` cycles in a row; a jump above factor × ṙ × the time between the two
  samples' stamps; |q − q_d| above the tracking-error bound (only when a reference is given).

Detection happens in the cycle whose data first shows the fault (count-based monitors: the cycle in which
the count is reached). ``present`` holds the causes whose condition is true in the latest cycle: a latched
cause that is still present refuses a reset. Units: rad, rad/s, N·m, s.

Real-time safe: no I/O, no exceptions. The fast path, when nothing is wrong, is one pass over the joints'
Python floats comparing each value with its threshold (NaN and inf fail every comparison; for n = 5 about
half the cost of the numpy calls on 5-element arrays it replaces); only a failure takes the slow path,
which works out which joint and monitor with numpy and allocates the small ``Hit`` records.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from hal.types import FloatArray, JointState, JointStatus
from safety.limits import Check, LimitSet
from safety.reactions import Cause

_FAULT_FLAGS = np.uint32(JointStatus.DRIVE_FAULT | JointStatus.COMM_LOST)
_NOT_FOLLOWING = np.uint32(JointStatus.NOT_FOLLOWING)
#: a drive out of operation: a fault only while ``Monitors.expect_powered``
_DROPOUT_FLAGS = np.uint32(JointStatus.NOT_ENABLED | JointStatus.BRAKE_ENGAGED)
#: a joint held outside its range trips again once it is pushed this much further out [rad]
ROM_RATCHET = 0.02
_STALE_FLAG = np.uint32(JointStatus.STALE)
# the slow paths' ufuncs as module globals: one lookup where ``np.`` costs two (about 16-27 ns a call)
_absolute, _subtract, _less = np.absolute, np.subtract, np.less


@dataclass(slots=True)
class Hit:
    """One monitor trip: the cause, the joint index (-1: not joint-specific), the value and the limit."""

    cause: Cause
    joint: int = -1
    value: float = math.nan
    limit: float = math.nan
    check: Check | None = None  # the limit comparison, for the message
    detail: str = ""  # extra text (an exception's repr), set off the fast path


@dataclass(frozen=True, slots=True)
class MonitorSettings:
    """Thresholds of the monitors that are not per-joint limits.

    Attributes:
        rom_outward_velocity: |q̇| [rad/s] beyond which a joint outside its range counts as moving out.
        tracking_error: |q − q_d| bound [rad], per joint or one for all.
        saturation_time: how long [s] |τ| ≥ peak may last.
        torque_rate_jump_factor: a requested |Δτ| per cycle above factor × ṙ·dt is a jump.
        stale_cycles: consecutive repeated/frozen samples that make a stale state.
        frozen_velocity: |q̇| [rad/s] above which an unchanged q is a frozen sensor.
        overrun_streak: consecutive late cycles that make a fault.
        stall_periods: a gap of this many control periods or more between two measured states is a stall
            (the loop was away: the drives held its last command all that time).
    """

    rom_outward_velocity: float = 0.02
    tracking_error: float | tuple[float, ...] = 0.2
    saturation_time: float = 0.2
    torque_rate_jump_factor: float = 2.0
    stale_cycles: int = 3
    frozen_velocity: float = 0.05
    overrun_streak: int = 10
    stall_periods: int = 100

    def frozen_quantum_limit(self, period_s: float) -> float:
        """The coarsest position quantum [rad] the frozen-sensor check tolerates at a control period of
        ``period_s`` [s]: ``stale_cycles · frozen_velocity · period_s``.

        A sound encoder of quantum r on a joint moving at |q̇| just above ``frozen_velocity`` gives at most
        ⌈r / (|q̇| · period_s)⌉ samples of the same q in a row, i.e. that many minus one repeats; the check
        trips at ``stale_cycles`` repeats, so it reads the moving joint as frozen unless r is within this limit.
        """
        return self.stale_cycles * self.frozen_velocity * period_s


class BackgroundFaults:
    """Exceptions stored by background threads (CAN receive, telemetry and event-log writers).

    ``store`` may be called from any thread; the loop reads ``first`` every cycle (one attribute read).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.first: tuple[str, BaseException] | None = None
        self.all: list[tuple[str, BaseException]] = []

    def store(self, source: str, exc: BaseException) -> None:
        """Record that thread ``source`` failed with ``exc``."""
        with self._lock:
            self.all.append((source, exc))
            if self.first is None:
                self.first = (source, exc)


class Monitors:
    """The per-cycle monitors for n joints. See the module docstring.

    Args:
        limits: the joints' limits.
        settings: the other thresholds.
        period_s: the control period [s].
        background: the exception slot the background threads store into.
    """

    def __init__(
        self, limits: LimitSet, settings: MonitorSettings, period_s: float, background: BackgroundFaults
    ) -> None:
        n = limits.n
        self.n = n
        self.limits = limits
        self.settings = settings
        self.dt = float(period_s)
        self.background = background
        self.saturation_cycles = max(1, round(settings.saturation_time / self.dt))
        self.tracking_bound = np.broadcast_to(np.asarray(settings.tracking_error, dtype=float), (n,)).copy()
        self.rate_jump = limits.torque_rate_max * self.dt * settings.torque_rate_jump_factor
        # the fast paths' thresholds as Python floats: clear = q < rom_hi, -q < -rom_lo, |q̇| < v_max, every status
        # 0; and |τ| < peak, |τ − τ_prev| < jump, |q − q_d| < tracking bound
        self._joints = range(n)
        self._rom_hi, self._neg_rom_lo = limits.rom_hi.tolist(), (-limits.rom_lo).tolist()
        self._v_max = limits.velocity_max.tolist()
        self._last_q = [math.nan] * n  # the last sample's q (NaN: none yet; NaN equals nothing)
        self._abs_dq = np.zeros(n)  # |q̇| of the latest state, filled off the fast path (frozen-sensor streaks)
        # "all zero" by the array's bytes: one bytes comparison, a third of count_nonzero's cost. A status of another
        # dtype than JointState's uint32 never equals the all-OK bytes: it takes the slow path, which reads the flags
        self._status_ok = np.zeros(n, dtype=np.uint32).tobytes()
        self._peak, self._tracking = limits.torque_peak.tolist(), self.tracking_bound.tolist()
        self._jump = self.rate_jump.tolist()
        self._prev_request: list[float] = [0.0] * n  # the controller's previous output (torque-rate jumps)
        # the slow path's command buffer [tau, tau - last, q - q_ref], signed; its absolute values against
        # [peak, jump, tracking]: clear = value < thr
        self._csigned = np.zeros(3 * n)
        self._cs_tau, self._cs_dtau, self._cs_e = (self._csigned[:n], self._csigned[n : 2 * n],
                                                   self._csigned[2 * n :])
        self._cbuf = np.zeros(3 * n)
        self._cthr = np.concatenate([limits.torque_peak, self.rate_jump, self.tracking_bound])
        self._cclear = np.zeros(3 * n, dtype=bool)
        self._saturating = False
        self._prev_request_cycle = -2
        self._period_ns = self.dt * 1e9
        self.elapsed_periods = 1.0  # control periods between the last two state stamps (≥ 1)
        # a gap of stall_periods periods, rounded to whole periods (stamps carry the clock's rounding)
        self._stall_gap = (settings.stall_periods - 0.5) * self._period_ns
        self.stalled = False  # the latest check's gap was a stall
        self._q_same = np.zeros(n, dtype=bool)  # per joint: q == the last sample's
        self._last_stamp = -1
        self.sat_count = np.zeros(n, dtype=np.int64)
        self.stale_count = 0  # the longest stale streak: of the whole state, or of one joint's frozen q
        self.stale_joint = -1  # the frozen joint whose streak that is (-1: the whole state)
        self._whole_stale = 0  # same stamp / STALE flag cycles in a row
        self._frozen = np.zeros(n, dtype=np.int64)  # per joint: frozen-q cycles in a row
        self.overrun_count = 0
        self.hits: list[Hit] = []  # the trips of the latest check (new list only on a trip)
        # set by the supervisor before each check: every drive should be in operation (torque written last
        # cycle, the run armed); then NOT_ENABLED / BRAKE_ENGAGED are drive faults
        self.expect_powered = False
        self.present: set[Cause] = set()  # causes whose condition held in the latest cycle
        self._pairs: set[tuple[Cause, int]] = set()  # (cause, joint) conditions of the latest cycle
        self._rom_reached = np.full(n, -ROM_RATCHET)  # the excursion at the last range-of-motion trip [rad]
        self._rom_dirty = False
        self._no_hits: list[Hit] = []

    def reset(self) -> None:
        """Clear the counters (start-up, or after an accepted reset)."""
        self.sat_count[:] = 0
        self.stale_count = 0
        self.stale_joint = -1
        self._whole_stale = 0
        self._frozen[:] = 0
        self.overrun_count = 0
        self._last_stamp = -1
        self._last_q = [math.nan] * self.n
        self._saturating = False
        self._pairs = set()
        self.present = set()
        self._rom_reached[:] = -ROM_RATCHET

    # ---- measured state -------------------------------------------------------------------------------
    def check_state(self, state: JointState, overrun: bool = False) -> bool:
        """Check one measured state; True when a monitor tripped (``hits`` lists them)."""
        qs, dqs, last_q = state.q.tolist(), state.dq.tolist(), self._last_q
        hi, neg_lo, v_max = self._rom_hi, self._neg_rom_lo, self._v_max
        clear, some_q_same = True, False  # clear: False on NaN/inf, any exceedance or status flag
        for j in self._joints:
            x, v = qs[j], dqs[j]
            if x == last_q[j]:
                some_q_same = True
            if not (x < hi[j] and -x < neg_lo[j] and abs(v) < v_max[j]):
                clear = False
        self._last_q = qs
        clear = clear and state.status.tobytes() == self._status_ok
        # stale: same stamp, STALE flag, or a bit-identical q while q̇ says it moves
        stamp = state.stamp_ns
        same_stamp = stamp == self._last_stamp
        gap = stamp - self._last_stamp
        self.elapsed_periods = gap / self._period_ns if self._last_stamp >= 0 and gap > self._period_ns else 1.0
        # the loop was away (a late cycle) and the drives held its last command for the whole gap; a gap after
        # repeated stamps on time is the sensor's (stale_state), not the loop's
        self.stalled = overrun and self._last_stamp >= 0 and gap >= self._stall_gap
        self._last_stamp = stamp
        finite, status_bad = True, False
        if same_stamp or some_q_same or not clear:
            finite = bool(np.isfinite(state.q).all() and np.isfinite(state.dq).all())
            status_bad = bool(state.status.any())
            self._q_same[:] = [x == y for x, y in zip(qs, last_q, strict=True)]
            _absolute(state.dq, self._abs_dq)
            self._count_stale(same_stamp or (status_bad and bool((state.status & _STALE_FLAG).any())),
                              some_q_same and finite)
        elif self.stale_count:
            self._count_stale(False, False)
        self.overrun_count = self.overrun_count + 1 if overrun else 0
        if (
            clear
            and not self.stale_count
            and self.overrun_count < self.settings.overrun_streak
            and not self.stalled
            and self.background.first is None
            and not self.present
        ):
            if self._rom_dirty:  # every joint is back inside its range: the ratchet starts over
                self._rom_reached[:] = -ROM_RATCHET
                self._rom_dirty = False
            self.hits = self._no_hits
            return False
        return self._state_slow_path(state, finite, status_bad)

    def _count_stale(self, whole: bool, some_q_same: bool) -> None:
        """Advance the stale streaks: ``whole`` (the whole state repeats) and, per joint, a q equal to the
        last sample's while |q̇| > ``frozen_velocity`` (a frozen sensor: one joint's is enough). Off the fast
        path (a repeated q, a repeated stamp, or a limit crossed); a few small temporaries."""
        self._whole_stale = self._whole_stale + 1 if whole else 0
        frozen = self._frozen
        if some_q_same:
            np.multiply(frozen + 1, self._q_same & (self._abs_dq > self.settings.frozen_velocity), out=frozen)
        else:
            frozen[:] = 0
        j = int(np.argmax(frozen))
        if frozen[j] > self._whole_stale:
            self.stale_count, self.stale_joint = int(frozen[j]), j
        else:
            self.stale_count, self.stale_joint = self._whole_stale, -1

    # ---- command --------------------------------------------------------------------------------------
    def check_command(self, cycle: int, tau: FloatArray, q: FloatArray, q_ref: FloatArray | None) -> bool:
        """Check the controller's torque (and tracking error when ``q_ref`` is given); True on a trip."""
        requested, prev, qs = tau.tolist(), self._prev_request, q.tolist()
        q_d = qs if q_ref is None else q_ref.tolist()  # no reference: no tracking error
        peak, jump, tracking = self._peak, self._jump, self._tracking
        # one pass: every |τ|, |τ − τ_prev| and |q − q_d| below its bound (False on NaN/inf), in consecutive cycles
        clear = cycle == self._prev_request_cycle + 1
        if clear:
            for j in self._joints:
                x = requested[j]
                if not (abs(x) < peak[j] and abs(x - prev[j]) < jump[j] and abs(qs[j] - q_d[j]) < tracking[j]):
                    clear = False
                    break
        self._prev_request = requested
        if not clear:
            self._cs_tau[:] = prev
            return self._command_slow_path(cycle, tau, q, q_ref)
        self._prev_request_cycle = cycle
        if self._saturating:
            self.sat_count[:] = 0
            self._saturating = False
        self.hits = self._no_hits
        return False

    def _command_slow_path(self, cycle: int, tau: FloatArray, q: FloatArray, q_ref: FloatArray | None) -> bool:
        """The checks of ``check_command`` with numpy, naming each trip (``_cs_tau``: the previous output)."""
        n = self.n
        c = self._cbuf
        prev = self._cs_tau  # the three blocks signed, then one absolute value of the whole buffer
        if cycle == self._prev_request_cycle + 1:
            _subtract(tau, prev, self._cs_dtau)
        else:  # the first controller cycle after a stop: no previous output, and no saturation in a row
            self._cs_dtau.fill(0.0)
            self.sat_count[:] = 0
        prev[:] = tau
        self._prev_request_cycle = cycle
        if q_ref is None:
            self._cs_e.fill(0.0)
        else:
            _subtract(q, q_ref, self._cs_e)
        _absolute(self._csigned, c)
        _less(c, self._cthr, self._cclear)
        if self._cclear.all():  # False on NaN/inf or any threshold reached
            if self._saturating:
                self.sat_count[:] = 0
                self._saturating = False
            self.hits = self._no_hits
            return False
        if not np.isfinite(tau).all():
            self.hits = [
                Hit(Cause.NONFINITE_COMMAND, int(j), float(tau[j])) for j in np.flatnonzero(~np.isfinite(tau))
            ]
            self.sat_count[:] = 0
            return True
        flags = c >= self._cthr
        flags[2 * n :] |= ~np.isfinite(c[2 * n :])  # a non-finite reference: the tracking error is unknown
        sat = flags[:n]
        self._saturating = bool(sat.any())
        self.sat_count += 1
        self.sat_count *= sat
        hits: list[Hit] = []
        for j in np.flatnonzero(self.sat_count >= self.saturation_cycles):
            hits.append(Hit(Cause.TORQUE_SATURATION, int(j), float(tau[j]), float(self._cthr[j]), Check.SATURATION))
        elapsed = self.elapsed_periods * self.dt
        for j in np.flatnonzero(flags[n : 2 * n] & (c[n : 2 * n] > self.rate_jump * self.elapsed_periods)):
            hits.append(Hit(Cause.TORQUE_RATE, int(j), float(c[n + j]) / elapsed, float(self.rate_jump[j]) / self.dt,
                            Check.TORQUE_RATE))
        for j in np.flatnonzero(flags[2 * n :] & ~(c[2 * n :] <= self.tracking_bound)):
            hits.append(Hit(Cause.TRACKING_ERROR, int(j), float(q[j] - q_ref[j]) if q_ref is not None else math.nan,
                            float(self.tracking_bound[j]), Check.TRACKING))
        self.hits = hits
        return bool(hits)

    # ---- slow path ------------------------------------------------------------------------------------
    def _state_slow_path(self, state: JointState, finite: bool, status_bad: bool) -> bool:
        lim = self.limits
        q, dq = state.q, state.dq
        found: list[Hit] = []
        if not finite:
            bad = ~(np.isfinite(q) & np.isfinite(dq))
            for j in np.flatnonzero(bad):
                value = float(q[j]) if not math.isfinite(float(q[j])) else float(dq[j])
                found.append(Hit(Cause.NONFINITE_STATE, int(j), value))
        else:
            for j in np.flatnonzero((q > lim.position_max) | (q < lim.position_min)):
                bound = lim.position_max[j] if q[j] > lim.position_max[j] else lim.position_min[j]
                found.append(Hit(Cause.POSITION_LIMIT, int(j), float(q[j]), float(bound), Check.HARD_LIMIT))
            v_out = self.settings.rom_outward_velocity
            above = q - lim.rom_hi
            excursion = np.maximum(above, lim.rom_lo - q)  # > 0: beyond the trip point [rad]
            moving_out = np.where(above > 0, dq > v_out, dq < -v_out)
            out = (excursion > 0) & (moving_out | (excursion > self._rom_reached + ROM_RATCHET))
            self._rom_reached = np.where(
                excursion <= 0, -ROM_RATCHET, np.where(out, np.maximum(self._rom_reached, excursion), self._rom_reached)
            )
            self._rom_dirty = bool((excursion > 0).any())
            for j in np.flatnonzero(out):
                bound = lim.rom_hi[j] if above[j] > 0 else lim.rom_lo[j]
                found.append(Hit(Cause.POSITION_ROM, int(j), float(q[j]), float(bound), Check.ROM))
            for j in np.flatnonzero(np.abs(dq) > lim.velocity_max):
                found.append(Hit(Cause.OVERSPEED, int(j), float(dq[j]), float(lim.velocity_max[j]), Check.OVERSPEED))
        if status_bad:
            mask = _FAULT_FLAGS | _DROPOUT_FLAGS if self.expect_powered else _FAULT_FLAGS
            for j in np.flatnonzero(state.status & mask):
                flags = JointStatus(int(state.status[j]))
                detail = str(flags) if flags & _FAULT_FLAGS else (
                    f"{flags}: the drive left operation while torque was being written")
                found.append(Hit(Cause.DRIVE_FAULT, int(j), float(int(state.status[j])), detail=detail))
            for j in np.flatnonzero(state.status & _NOT_FOLLOWING):
                found.append(Hit(Cause.NOT_FOLLOWING, int(j), float(int(state.status[j]))))
        # joint-wise conditions: a hit on onset only (a (cause, joint) pair absent in the previous cycle)
        pairs = {(h.cause, h.joint) for h in found}
        hits = [h for h in found if (h.cause, h.joint) not in self._pairs]
        self._pairs = pairs
        present = {c for c, _ in pairs}
        # a streak is the condition (present: refuses a reset) once it is as long as its limit, not at its start
        if self.stale_count >= self.settings.stale_cycles:
            present.add(Cause.STALE_STATE)
            if self.stale_count == self.settings.stale_cycles:
                hits.append(Hit(Cause.STALE_STATE, self.stale_joint, float(self.stale_count),
                                float(self.settings.stale_cycles)))
        if self.overrun_count >= self.settings.overrun_streak:
            present.add(Cause.OVERRUN_STREAK)
            if self.overrun_count == self.settings.overrun_streak:
                hits.append(Hit(Cause.OVERRUN_STREAK, -1, float(self.overrun_count),
                                float(self.settings.overrun_streak)))
        if self.stalled:  # one event, not a condition that persists: the next state comes on time again
            hits.append(Hit(Cause.STALL, -1, self.elapsed_periods * self.dt, self.settings.stall_periods * self.dt))
        bg = self.background.first
        if bg is not None:
            present.add(Cause.BACKGROUND_EXCEPTION)
            if Cause.BACKGROUND_EXCEPTION not in self.present:
                hits.append(Hit(Cause.BACKGROUND_EXCEPTION, detail=f"{bg[0]}: {bg[1]!r}"))
        self.present = present
        self.hits = hits if hits else self._no_hits
        return bool(hits)
