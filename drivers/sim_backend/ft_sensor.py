"""The simulator's F/T cuff sensor: the wrench the simulated patient applies at the cuff, as a sensor reads it.

The simulated patient (``patient.py``) gives a joint torque τ_p. Where the patient acts through the cuff, the
cuff carries the least-norm wrench that makes it, W = (J_Sᵀ)⁺ τ_p (``cuff_wrench``, J_S the sensor frame's
Jacobian in its own axes at the true pose; the pseudo-inverse truncated at ``TRANSMIT_RCOND`` of the largest
singular value). The joint torque the cuff transmits is J_Sᵀ W, τ_p projected onto the range of J_Sᵀ. What a
single cuff cannot transmit is τ_p's component in the null space of J_S: none while J_S has full rank n, but
near a singular pose (elbow extended: shoulder rotation and pronation turn about one line, so equal and
opposite torques on them reach the cuff as no wrench) the patient acts through the arm's other contacts
(the upper-arm cuff): the plant still gets all of τ_p, and the sensor does not see that part. A wrench in
the null space of J_Sᵀ (pulling along a direction the robot cannot move) makes no joint torque; the
patient model has none.

A reading is W + bias + noise: the bias constant [N, N·m] per axis, the noise Gaussian (σ per force and
per moment axis) from a generator seeded at construction, so readings are deterministic for a seed.
Units: N, N·m, m, rad. Called once per control period by the sim driver; one Jacobian and one 6×n
least-squares solve (allocates; simulation work).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from drivers.ft_cuff import DEFAULT_CUTOFF_HZ, CuffMount, CuffSensor, read_cutoff, read_mount, sensor_model
from hal.config_section import Section
from hal.types import FloatArray

#: singular values of J_S below this share of the largest are not transmitted by the cuff (``cuff_wrench``)
TRANSMIT_RCOND = 0.01
MAX_NOISE_FORCE = 100.0  # N (σ)
MAX_NOISE_MOMENT = 10.0  # N·m (σ)
MAX_BIAS = (1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0)  # N, N·m


@dataclass(frozen=True)
class SimSensorSpec:
    """The simulated sensor's mount, filter and errors, as the deploy config's ``ft_sensor`` gives them."""

    mount: CuffMount = field(default_factory=CuffMount)
    cutoff_hz: float | None = DEFAULT_CUTOFF_HZ
    tare_samples: int = 100
    noise_force: float = 0.0
    noise_moment: float = 0.0
    bias: FloatArray = field(default_factory=lambda: np.zeros(6))
    seed: int = 0

    @classmethod
    def from_section(cls, sec: Section, model: pin.Model, period_s: float) -> SimSensorSpec:
        """Read an ``ft_sensor`` section (docs/interaction.md lists its keys); calls ``sec.done()``."""
        bias = sec.vector("bias", 6, [0.0] * 6, broadcast=False)
        for i, (b, hi) in enumerate(zip(bias, MAX_BIAS, strict=True)):
            if abs(b) > hi:
                raise sec.error(f"bias[{i}]", f"value {b:g} is outside [{-hi:g}, {hi:g}]")
        spec: dict[str, Any] = {
            "mount": read_mount(sec, model), "cutoff_hz": read_cutoff(sec, period_s),
            "tare_samples": sec.integer("tare_samples", 100, lo=1, hi=100_000),
            "noise_force": sec.number("noise_force", 0.0, lo=0.0, hi=MAX_NOISE_FORCE),
            "noise_moment": sec.number("noise_moment", 0.0, lo=0.0, hi=MAX_NOISE_MOMENT),
            "bias": bias, "seed": sec.integer("seed", 0, lo=0, hi=2**32 - 1),
        }
        sec.done()
        return cls(**spec)


class SimulatedCuffSensor:
    """The readings of a six-axis sensor at the cuff of the simulated arm (see the module docstring)."""

    def __init__(self, model: pin.Model, spec: SimSensorSpec) -> None:
        self.spec = spec
        self.model, self.frame_id = sensor_model(model, spec.mount)
        self.data = self.model.createData()
        self._sigma = np.array([spec.noise_force] * 3 + [spec.noise_moment] * 3)
        self._bias = np.asarray(spec.bias, dtype=float)
        self.rng = np.random.default_rng(spec.seed)
        self.wrench = np.zeros(6)  # the last reading's true cuff wrench [N, N·m]

    def cuff_wrench(self, q: FloatArray, tau_patient: FloatArray) -> FloatArray:
        """W = (J_Sᵀ)⁺ τ_p [N, N·m]: the least-norm cuff wrench making the patient's torque at the true pose q."""
        J = pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, pin.ReferenceFrame.LOCAL)
        return np.asarray(np.linalg.lstsq(J.T, tau_patient, rcond=TRANSMIT_RCOND)[0])

    def read(self, q: FloatArray, tau_patient: FloatArray) -> FloatArray:
        """One reading [N, N·m] in the sensor frame, with the patient's torque ``tau_patient`` acting at q."""
        self.wrench = self.cuff_wrench(q, tau_patient)
        reading = self.wrench + self._bias
        if self._sigma.any():
            reading += self.rng.normal(0.0, 1.0, 6) * self._sigma
        return reading


class SimFtCuff:
    """The simulated sensor and the driver's processing of its readings (``drivers.ft_cuff.CuffSensor``), on
    one mount: what the sim driver fills ``JointState.tau_interaction`` with."""

    def __init__(self, model: pin.Model, spec: SimSensorSpec, period_s: float) -> None:
        self.spec = spec
        self.source = SimulatedCuffSensor(model, spec)
        self.processing = CuffSensor(model, spec.mount, period_s=period_s, cutoff_hz=spec.cutoff_hz)

    def reset(self) -> None:
        """Reseed the noise (a configure starts the readings over)."""
        self.source.rng = np.random.default_rng(self.spec.seed)

    def tare(self, q: FloatArray, tau_patient: FloatArray) -> None:
        """Tare on ``tare_samples`` readings at the true pose q with the patient's torque ``tau_patient``."""
        self.processing.tare(np.array([self.source.read(q, tau_patient) for _ in range(self.spec.tare_samples)]))

    def torque(self, q_true: FloatArray, q_measured: FloatArray, tau_patient: FloatArray) -> FloatArray:
        """The joint torque [N·m] of this period's reading: the wrench at the true pose, Jᵀ at the measured one
        (the processing's own array, rewritten by the next call)."""
        return self.processing.update(self.source.read(q_true, tau_patient), q_measured)
