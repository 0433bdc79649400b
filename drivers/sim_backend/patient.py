"""A simulated patient: the torque a person's arm puts on the exoskeleton, per joint.

τ_patient = s·clip(K(q_i − q) + D(q̇_i − q̇), ±τ_max)   voluntary effort, strength s ∈ [0, 1]
          − k_sp·max(|q̇| − v_catch, 0)·sign q̇         spasticity (Lance: resistance above a catch velocity)
          + A·sin(2π f t + φ)                          tremor, 4–8 Hz

The intention q_i follows each cue (a goal pose of the exercise) after a reaction delay, as a
minimum-jerk movement (Flash & Hogan: a quintic from the current intention, velocity and acceleration to
rest at the goal, over ``movement_time``). Fatigue: s = s₀·max(floor, (1 − per_repetition)^k) at the k-th
repetition after ``fatigue_onset`` (k = max(0, repetition − onset)). No term compensates the arm's
weight: the plant lumps the arm with the exoskeleton, and the modes' gravity compensation is the robot's
share. Deterministic for a seed (the tremor phases).

Units: rad, rad/s, N·m, N·m/rad, N·m·s/rad, s, Hz. Called once per control period by the sim driver,
with the plant's true state (the patient feels the true arm); a few numpy operations, no allocation
beyond temporaries.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from hal.config_section import Section
from hal.types import FloatArray


@dataclass(frozen=True)
class PatientModel:
    """The simulated patient's parameters, per joint where a vector (see the module docstring)."""

    strength: FloatArray
    max_torque: FloatArray
    stiffness: FloatArray
    damping: FloatArray
    reaction_delay_s: float
    movement_time_s: float
    spasticity_gain: FloatArray
    catch_velocity: FloatArray
    tremor_amplitude: FloatArray
    tremor_hz: float
    fatigue_per_repetition: float
    fatigue_floor: float
    seed: int
    fatigue_onset: int = 0

    @classmethod
    def from_section(cls, sec: Section, n: int) -> PatientModel:
        """Read a patient profile's ``simulated`` section; a per-joint key takes a number or n numbers."""
        def joints(key: str, default: float, lo: float = 0.0, hi: float = np.inf) -> FloatArray:
            values = np.asarray(sec.vector(key, n, default), dtype=float)
            bad = ~((values >= lo) & (values <= hi))
            if bad.any():
                j = int(np.argmax(bad))
                raise sec.error(key, f"joint {j}: {values[j]:g} is outside [{lo:g}, {hi:g}]")
            return values

        model = cls(
            strength=joints("strength", 0.0, 0.0, 1.0),
            max_torque=joints("max_torque", 10.0, 0.0, 200.0),
            stiffness=joints("stiffness", 60.0, 0.0, 5000.0),
            damping=joints("damping", 4.0, 0.0, 500.0),
            reaction_delay_s=sec.number("reaction_delay", 0.2, lo=0.0, hi=2.0),
            movement_time_s=sec.number("movement_time", 1.5, lo=0.1, hi=20.0),
            spasticity_gain=joints("spasticity_gain", 0.0, 0.0, 100.0),
            catch_velocity=joints("catch_velocity", 1.0, 0.0, 10.0),
            tremor_amplitude=joints("tremor_amplitude", 0.0, 0.0, 10.0),
            tremor_hz=sec.number("tremor_hz", 6.0, lo=4.0, hi=8.0),
            fatigue_per_repetition=sec.number("fatigue_per_repetition", 0.0, lo=0.0, hi=0.5),
            fatigue_floor=sec.number("fatigue_floor", 0.3, lo=0.0, hi=1.0),
            seed=sec.integer("seed", 0, lo=0, hi=2**32 - 1),
            fatigue_onset=sec.integer("fatigue_onset", 0, lo=0, hi=10_000),
        )
        sec.done()
        return model


def quintic_coefficients(p0: FloatArray, v0: FloatArray, a0: FloatArray, goal: FloatArray,
                         duration: float) -> FloatArray:
    """Coefficients c[0..5] (rows) of the quintic from (p0, v0, a0) to rest at ``goal`` in ``duration``."""
    T = duration
    d = goal - p0
    return np.array([
        p0, v0, 0.5 * a0,
        (20.0 * d - 12.0 * v0 * T - 3.0 * a0 * T**2) / (2.0 * T**3),
        (-30.0 * d + 16.0 * v0 * T + 3.0 * a0 * T**2) / (2.0 * T**4),
        (12.0 * d - 6.0 * v0 * T - a0 * T**2) / (2.0 * T**5),
    ])


def quintic_state(c: FloatArray, tau: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Position, velocity and acceleration of the quintic ``c`` at τ seconds after its start."""
    powers = tau ** np.arange(6)
    p = powers @ c
    v = (np.arange(1, 6) * powers[:5]) @ c[1:]
    a = (np.array([2.0, 6.0, 12.0, 20.0]) * powers[:4]) @ c[2:]
    return p, v, a


class SimulatedPatient:
    """The torque of one simulated patient (see the module docstring).

    Args:
        model: the parameters.
        n: the number of joints.
    """

    def __init__(self, model: PatientModel, n: int) -> None:
        self.model = model
        self.n = n
        phases = np.random.default_rng(model.seed).uniform(0.0, 2.0 * np.pi, n)
        self._tremor_phase = phases
        self._cues: deque[tuple[float, FloatArray, int]] = deque()
        self.reset(0.0, np.zeros(n))

    def reset(self, t: float, q: FloatArray) -> None:
        """At rest at q, intending to stay there, at the first repetition."""
        self._plan = quintic_coefficients(np.array(q, dtype=float), np.zeros(self.n), np.zeros(self.n),
                                          np.array(q, dtype=float), self.model.movement_time_s)
        self._plan_start = t
        self._cues.clear()
        self.repetition = 0

    def cue(self, t: float, goal: FloatArray, repetition: int) -> None:
        """The exercise shows a goal pose at time t [s] in its ``repetition``-th repetition (from 0); the
        patient starts moving to it ``reaction_delay`` later."""
        self._cues.append((t + self.model.reaction_delay_s, np.array(goal, dtype=float), repetition))

    def strength(self) -> FloatArray:
        """The strength per joint now, fatigue included."""
        m = self.model
        tired = max(0, self.repetition - m.fatigue_onset)
        return m.strength * max(m.fatigue_floor, (1.0 - m.fatigue_per_repetition) ** tired)

    def intention(self, t: float) -> tuple[FloatArray, FloatArray]:
        """The intended position and velocity at t [s] (due cues start their movements)."""
        m = self.model
        while self._cues and self._cues[0][0] <= t:
            start, goal, self.repetition = self._cues.popleft()
            p, v, a = quintic_state(self._plan, min(start - self._plan_start, m.movement_time_s))
            self._plan = quintic_coefficients(p, v, a, goal, m.movement_time_s)
            self._plan_start = start
        tau = t - self._plan_start
        if tau >= m.movement_time_s:
            return quintic_state(self._plan, m.movement_time_s)[0], np.zeros(self.n)
        p, v, _ = quintic_state(self._plan, max(tau, 0.0))
        return p, v

    def torque(self, t: float, q: FloatArray, dq: FloatArray) -> FloatArray:
        """The patient's joint torque [N·m] at t [s] on the arm at (q, q̇)."""
        m = self.model
        q_i, dq_i = self.intention(t)
        effort = np.clip(m.stiffness * (q_i - q) + m.damping * (dq_i - dq), -m.max_torque, m.max_torque)
        spastic = m.spasticity_gain * np.maximum(np.abs(dq) - m.catch_velocity, 0.0) * np.sign(dq)
        tremor = m.tremor_amplitude * np.sin(2.0 * np.pi * m.tremor_hz * t + self._tremor_phase)
        return self.strength() * effort - spastic + tremor
