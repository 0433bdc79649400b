"""The simulated plant as a hal driver.

Clock policies:

- ``lockstep``: simulated time. ``write()`` holds the command for one control period and advances the
  plant by exactly that period; ``read()`` measures. Runs as fast as the CPU allows and is bit-for-bit
  repeatable.
- ``wall``: the plant follows the monotonic clock. ``read()`` first advances the plant, with the last
  command held, to the current wall time (whole control periods), then measures; ``write()`` only
  latches the command. Use under the real-time scheduler.

``stall(periods)`` (lockstep) reproduces a late cycle deterministically: the plant runs on for that many
control periods with the last command held, as it does in real time while the loop is stalled; the next
loop step then skips ahead by ``periods + 1``.

``JointState.ddq`` is the difference of successive measured velocities over the elapsed time
(unfiltered, as a drive would give it).

Ownership: ``read()`` returns the driver's one ``state``, rewritten in place by the next read (its arrays
too); a caller that keeps a state across reads keeps ``state.copy()``. Real-time safe: ``read`` and ``write``
allocate no array, with sensor noise, quantisation and an actuation delay too (the plant measures into the
state's arrays and steps in its own, off its braked path); an F/T cuff sensor's reading does (``ft_sensor``).
"""

from __future__ import annotations

import time
from typing import ClassVar, Literal

import numpy as np
from numba import float64, njit, void

from drivers.sim_backend.ft_sensor import SimFtCuff
from drivers.sim_backend.patient import SimulatedPatient
from drivers.sim_backend.plant import Plant
from hal.interface import JointInterface
from hal.types import CommandMode, FloatArray, JointCommand, JointState, JointStatus, WriteStatus

Clock = Literal["lockstep", "wall"]
_OK = WriteStatus.OK  # a module global: on Python 3.11 an enum member by attribute costs about 0.1 µs
_V = float64[::1]


@njit(void(_V, _V, float64, _V, _V, _V, _V), cache=True, nogil=True, error_model="numpy")
def _measured(q_in: FloatArray, dq_in: FloatArray, elapsed: float, last_dq: FloatArray, q: FloatArray,
              dq: FloatArray, ddq: FloatArray) -> None:
    """In place: q, q̇ ← the measurement; q̈ ← (q̇ − last q̇) / elapsed when elapsed > 0 (else kept); last q̇ ← q̇.
    ``q_in``, ``dq_in`` may be ``q``, ``dq`` themselves."""
    for j in range(q.shape[0]):
        q[j] = q_in[j]
        dq[j] = dq_in[j]
        if elapsed > 0.0:
            ddq[j] = (dq[j] - last_dq[j]) / elapsed
        last_dq[j] = dq[j]


class SimJointInterface(JointInterface):
    """n simulated joints backed by ``Plant``.

    Args:
        plant: the plant to drive.
        joint_names: names in the plant's joint order.
        period_s: the control period [s]; the plant advances in whole periods.
        clock: ``"lockstep"`` or ``"wall"`` (see the module docstring).
        q0, dq0: initial state [rad], [rad/s] (default: zeros): q0 from ``configure()`` (brakes engaged, so
            at rest), dq0 from ``activate()`` (brakes released) as long as the plant has not run yet (a
            research scenario's initial velocity; a braked joint cannot move).
        patient: a simulated patient whose torque acts on the arm, computed once per control period from
            the true state (None: no patient). ``patient_torque`` keeps the last period's [N·m].
        interaction_sensor: an ideal interaction-torque sensor: ``JointState.tau_interaction`` is the
            patient's torque over the last period (False: None, and the loop estimates it).
        ft_cuff: an F/T sensor at a cuff (``ft_sensor.SimFtCuff``): ``JointState.tau_interaction`` is Jᵀ W of
            its reading of the patient's cuff wrench at the measured pose, tared at ``activate()``.
    """

    supported_modes: ClassVar[frozenset[CommandMode]] = frozenset({CommandMode.TORQUE})

    def __init__(
        self,
        plant: Plant,
        joint_names: list[str],
        *,
        period_s: float,
        clock: Clock = "lockstep",
        q0: FloatArray | None = None,
        dq0: FloatArray | None = None,
        patient: SimulatedPatient | None = None,
        interaction_sensor: bool = False,
        ft_cuff: SimFtCuff | None = None,
    ) -> None:
        super().__init__(joint_names)
        if interaction_sensor and ft_cuff is not None:
            raise ValueError("give the ideal interaction sensor or an F/T cuff sensor, not both")
        if plant.n != self.n:
            raise ValueError(f"plant has {plant.n} joints, {self.n} names given")
        if clock not in ("lockstep", "wall"):
            raise ValueError(f"clock must be 'lockstep' or 'wall', not {clock!r}")
        self.plant = plant
        self.period_s = float(period_s)
        self.clock: Clock = clock
        self.q0 = np.zeros(self.n) if q0 is None else np.asarray(q0, dtype=float)
        self.dq0 = np.zeros(self.n) if dq0 is None else np.asarray(dq0, dtype=float)
        self._tau = np.zeros(self.n)
        self._status = np.zeros(self.n, dtype=np.uint32)
        self._last_dq = np.zeros(self.n)  # the previous read's q̇ (its own array)
        self._last_t = 0.0
        self._wall_origin_ns = 0
        self._periods = 0
        self.patient = patient
        self.patient_torque = np.zeros(self.n)
        self.interaction_sensor = interaction_sensor
        self.ft_cuff = ft_cuff
        self.state = JointState.zeros(self.n)  # the one state ``read`` rewrites
        self._sensed = np.zeros(self.n)  # state.tau_interaction with the ideal sensor

    def _configure(self) -> None:
        self.plant.reset(self.q0, self.dq0)
        self.plant.set_brakes(True)
        self._status[:] = JointStatus.BRAKE_ENGAGED
        self._last_dq[...] = self.dq0
        self._last_t = 0.0
        self._periods = 0
        if self.patient is not None:
            self.patient.reset(0.0, self.q0)
        if self.ft_cuff is not None:
            self.ft_cuff.reset()

    def _activate(self) -> None:
        self.plant.set_brakes(False)
        if self.plant.ticks == 0:  # not run yet: the initial velocity the brakes held back
            self.plant.dq = self.dq0.copy()
        self._status[:] = JointStatus.OK
        if self.ft_cuff is not None:  # the bias at enable, with the patient's torque acting now
            self.ft_cuff.tare(self.plant.q, self.patient_torque)
        self._wall_origin_ns = time.monotonic_ns() - round(self.plant.t * 1e9)

    def _deactivate(self) -> None:
        self._write(self._torque_off)

    def _read(self) -> JointState:
        if self.clock == "wall" and self.lifecycle.value == "active":
            due = (time.monotonic_ns() - self._wall_origin_ns) // round(self.period_s * 1e9)
            if due > self._periods:
                self._advance(int(due) - self._periods)
        st, plant = self.state, self.plant
        q, dq = st.q, st.dq
        if plant.noise_q > 0 or plant.noise_dq > 0 or plant.encoder_resolution:
            plant.measure_into(q, dq)
            true_q, true_dq = q, dq
        else:  # the true state, copied by the compiled call
            true_q, true_dq = plant.q, plant.dq
        t = plant.t
        _measured(true_q, true_dq, t - self._last_t, self._last_dq, q, dq, st.ddq)
        self._last_t = t
        st.tau[...] = plant.tau_applied
        st.stamp_ns = round(t * 1e9)
        st.status[...] = self._status
        if self.interaction_sensor:
            self._sensed[...] = self.patient_torque
            st.tau_interaction = self._sensed
        elif self.ft_cuff is not None:
            st.tau_interaction = self.ft_cuff.torque(plant.q, q, self.patient_torque)
        else:
            st.tau_interaction = None
        return st

    def cue(self, goal: FloatArray, repetition: int) -> None:
        """Show the simulated patient the exercise's next goal pose [rad] now (no patient: nothing)."""
        if self.patient is not None:
            self.patient.cue(self.plant.t, goal, repetition)

    def stall(self, periods: int) -> None:
        """Lockstep: advance the plant ``periods`` control periods with the last command held (a stalled
        loop; see the module docstring). Not real-time work: a test and drill tool."""
        if self.clock != "lockstep":
            raise ValueError("stall() simulates a late cycle under lockstep; in wall time just be late")
        self._advance(periods)

    def _advance(self, periods: int) -> None:
        """Run the plant ``periods`` control periods with the command held (and the patient's torque, which
        is recomputed every period)."""
        if self.patient is None:
            if periods > 0:
                self.plant.step(self._tau, periods * self.period_s)
        else:
            plant = self.plant
            for _ in range(periods):
                self.patient_torque = self.patient.torque(plant.t, plant.q, plant.dq)
                plant.step(self._tau, self.period_s, self.patient_torque)
        self._periods += max(periods, 0)

    def _write(self, command: JointCommand) -> WriteStatus:
        if command.brake:
            self.plant.set_brakes(True)
            self._tau.fill(0.0)
            self._status[:] = JointStatus.BRAKE_ENGAGED
        else:
            if self.plant.any_brake_engaged:
                self.plant.set_brakes(False)
                self._status[:] = JointStatus.OK
            self._tau[...] = command.values
        if self.clock == "lockstep":
            self._advance(1)
        return _OK
