"""Simulation scenarios (``configs/scenarios/*.yaml``): analytic references, initial state, plant error,
disturbance and sensor model. These are research cases run in lockstep by ``exort simulate``/``compare``;
therapy sessions for patients are ``exort.trajectory.session``.

Reference: q_d(t) = offset + A · sin(ω t + φ), with analytic q̇_d, q̈_d and the jerk q⃛_d.
Disturbance: the paper's f(t) = a · sin(ω_f t + φ_f) · step(t − t₀), entering as M q̈ + h + f = τ, so
the plant's external torque is −scale · f(t). Step loads: joint i's external torque is ``step_torque[i]``
[N·m] from ``step_start[i]`` [s] on (added to the motor torque as it is). Optional constant hand force
F [N] from ``start``. Actuation delay: a command acts ``actuation_delay_cycles`` control periods after it
is written (``Plant``'s ``actuation_delay``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, cast

import numpy as np

from drivers.sim_backend.build import make_plant, sensor_options
from drivers.sim_backend.plant import DEFAULT_INTEGRATOR, INTEGRATORS, Integrator, Plant
from exort.config import read_yaml
from exort.loop.scheduler import rate_problem
from exort.model import RobotModel
from exort.paths import find_config
from exort.research import waves
from exort.trajectory.reference import Reference, ReferenceSource
from hal.config_section import Section
from hal.errors import ConfigError
from hal.types import FloatArray

#: a step load starts at the first plant sub-step whose time, a product of the tick count and the sub-step, is
#: at its start less this rounding allowance [s] (far below any sub-step)
TIME_TOLERANCE_S = 1e-9
#: upper bounds of a scenario: the run is held in memory (about 400 bytes a control cycle); the control rate is
#: one the scheduler holds (``exort.loop.scheduler.rate_problem``)
MAX_DURATION_S = 600.0
MAX_PLANT_RATE_HZ = 100_000.0
MAX_OMEGA = 1000.0  # rad/s of a reference or disturbance sinusoid (ω³ of the jerk stays finite)


@dataclass
class Sinusoid:
    """offset + amplitude · sin(omega · t + phase), per joint. Units of the signal (rad or N·m); ω in rad/s."""

    amplitude: FloatArray
    omega: float
    phase: FloatArray
    offset: FloatArray

    def __post_init__(self) -> None:
        # contiguous float64 copies, as the compiled evaluation (``exort.research.waves``) takes them
        self.amplitude, self.phase, self.offset = (np.ascontiguousarray(x, dtype=float)
                                                   for x in (self.amplitude, self.phase, self.offset))
        self.omega = float(self.omega)

    def value(self, t: float) -> FloatArray:
        """offset + A sin(ω t + φ) at t [s], a new array (one compiled call)."""
        out = np.empty(self.amplitude.shape[0])
        waves.scaled_value_into(t, self.omega, self.amplitude, self.phase, self.offset, 1.0, out)
        return out


class AnalyticReference(ReferenceSource):
    """The sinusoidal reference with its first three derivatives; a ``ReferenceSource`` too.

    ``next(dt)`` advances by whole control periods of ``period_s`` and samples at t = k · period_s from the
    period count k (no drift from summing dt); it returns one ``Reference`` rewritten in place every call
    (copy it to keep it) and allocates nothing. ``sample(t)`` returns a new one. Both are one compiled call
    (``exort.research.waves.derivatives_into``).
    """

    def __init__(self, wave: Sinusoid, period_s: float) -> None:
        self.wave = wave
        self.period_s = float(period_s)
        self.t = 0.0
        self._periods = 0
        self._omega2, self._omega3 = wave.omega**2, wave.omega**3
        self._rows = np.empty((4, wave.amplitude.shape[0]))
        self._next = Reference(*self._rows)  # next()'s result, rows of _rows

    def sample(self, t: float) -> Reference:
        """The reference at t [s]: q_d and its first three derivatives, a new ``Reference``."""
        rows = np.empty_like(self._rows)
        self._into(t, rows)
        return Reference(*rows)

    def _into(self, t: float, rows: FloatArray) -> None:
        w = self.wave
        waves.derivatives_into(t, w.omega, self._omega2, self._omega3, w.amplitude, w.phase, w.offset, rows)

    def start(self, q: FloatArray, dq: FloatArray) -> Reference:
        self.t = 0.0
        self._periods = 0
        return self.sample(0.0)

    def next(self, dt: float) -> Reference:
        self._periods += round(dt / self.period_s)
        self.t = self._periods * self.period_s
        self._into(self.t, self._rows)
        return self._next

    @property
    def done(self) -> bool:
        return False


@dataclass
class Scenario:
    """One simulation case. Times in s, rates in Hz, angles in rad, torques in N·m, forces in N."""

    name: str
    source: str
    description: str
    duration: float
    rate_hz: float
    plant_rate_hz: float
    q0: FloatArray
    dq0: FloatArray
    reference_wave: Sinusoid
    disturbance: Sinusoid | None = None
    disturbance_start: float = 0.0
    disturbance_scale: float = 1.0
    step_torque: FloatArray | None = None
    step_start: FloatArray | None = None
    hand_force: FloatArray | None = None
    hand_force_start: float = 0.0
    length_scale: float = 1.0
    mass_scale: float = 1.0
    com_scale: float | None = None
    payload: float = 0.0
    noise_q: float = 0.0
    noise_dq: float = 0.0
    encoder_resolution: float | None = None
    seed: int = 0
    actuation_delay_cycles: int = 0
    plant_integrator: Integrator = DEFAULT_INTEGRATOR

    @property
    def reference(self) -> AnalyticReference:
        """A fresh reference source for this scenario, at its control rate."""
        return AnalyticReference(self.reference_wave, 1.0 / self.rate_hz)

    @property
    def cycles(self) -> int:
        """Number of control cycles in the scenario."""
        return round(self.duration * self.rate_hz)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (for sweeps and tuning)."""
        return replace(self, **changes)

    @property
    def step_onsets(self) -> tuple[float, ...]:
        """The start times [s] of the joints' step loads (for the RECOVERY index); () without any."""
        if self.step_start is None or self.step_torque is None:
            return ()
        return tuple(float(t) for t in self.step_start[self.step_torque != 0.0])

    @property
    def has_joint_torque(self) -> bool:
        """True when the plant has an external joint torque (a disturbance or step loads)."""
        return self.disturbance is not None or self.step_torque is not None

    def disturbance_torque(self, t: float) -> FloatArray:
        """The plant's external joint torque at t [N·m], a new array (``JointTorque``)."""
        out = np.zeros(self.q0.shape[0])
        JointTorque(self).into(t, out, out)
        return out

    def hand_force_at(self, t: float) -> FloatArray:
        """The hand force at t [N] (world frame)."""
        if self.hand_force is None or t < self.hand_force_start:
            return np.zeros(3)
        return self.hand_force


class JointTorque:
    """A scenario's external joint torque [N·m] as the plant takes it (``Plant``'s ``joint_torque_into``):
    −scale · f(t) after the disturbance's start, plus the step loads that have started. ``into`` is one
    compiled call (``waves.joint_torque_into``) that writes into the caller's array: real-time safe."""

    def __init__(self, scenario: Scenario) -> None:
        n = scenario.q0.shape[0]
        d = scenario.disturbance
        if d is None:
            self._wave = (math.inf, 0.0, 0.0, np.zeros((3, n)))
        else:
            rows = np.ascontiguousarray([d.amplitude, d.phase, d.offset], dtype=float)
            self._wave = (float(scenario.disturbance_start), d.omega, -scenario.disturbance_scale, rows)
        torque, start = scenario.step_torque, scenario.step_start
        self._steps = (np.empty((2, 0)) if torque is None or start is None  # no step loads
                       else np.ascontiguousarray([torque, start - TIME_TOLERANCE_S], dtype=float))

    def into(self, t: float, base: FloatArray, out: FloatArray) -> None:
        """base + the torque at t [s] into ``out`` (n,; may be ``base``)."""
        waves.joint_torque_into(t, *self._wave, self._steps, base, out)


def build_plant(scenario: Scenario, robot: RobotModel) -> Plant:
    """The scenario's plant: ``robot`` with the scenario's model error, disturbance and sensor model."""
    plant_robot = robot.perturbed(
        length_scale=scenario.length_scale,
        mass_scale=scenario.mass_scale,
        com_scale=scenario.com_scale,
        payload=scenario.payload,
    )
    return make_plant(
        plant_robot,
        rate_hz=scenario.plant_rate_hz,
        integrator=scenario.plant_integrator,
        joint_torque_into=JointTorque(scenario).into if scenario.has_joint_torque else None,
        hand_force=scenario.hand_force_at if scenario.hand_force is not None else None,
        noise_q=scenario.noise_q,
        noise_dq=scenario.noise_dq,
        encoder_resolution=scenario.encoder_resolution,
        seed=scenario.seed,
        actuation_delay=scenario.actuation_delay_cycles / scenario.rate_hz,
    )


def _sinusoid(sec: Section, n: int) -> Sinusoid:
    return Sinusoid(
        amplitude=sec.vector("amplitude", n),
        omega=sec.number("omega", lo=0.0, hi=MAX_OMEGA),
        phase=sec.vector("phase_pi", n, np.zeros(n)) * math.pi,
        offset=sec.vector("offset", n, np.zeros(n)),
    )


def read_rates(sec: Section) -> tuple[float, float, float]:
    """``duration`` [s], ``rate_hz`` and ``plant_rate_hz`` (a whole multiple of it) of a scenario or family file."""
    duration = sec.number("duration", lo=1e-3, hi=MAX_DURATION_S)
    rate = sec.number("rate_hz", 1000.0)
    problem = rate_problem(rate)
    if problem is not None:
        raise sec.error("rate_hz", problem)
    plant_rate = sec.number("plant_rate_hz", 5000.0, lo=1.0, hi=MAX_PLANT_RATE_HZ)
    if plant_rate < rate or abs(plant_rate / rate - round(plant_rate / rate)) > 1e-9:
        raise sec.error("plant_rate_hz", f"{plant_rate} must be a whole multiple of rate_hz {rate}")
    return duration, rate, plant_rate


def load_scenario(path_or_name: str | Path, n_joints: int = 5) -> Scenario:
    """Load ``configs/scenarios/<name>.yaml`` or a path; ``FAMILY#K`` or ``FAMILY#vK`` is a family's training or
    validation member (``exort.research.family``). Errors name the file and the key."""
    scenarios = load_scenarios(path_or_name, n_joints)
    if len(scenarios) != 1:
        raise ConfigError(f"a scenario family of {len(scenarios)} training members; name one: "
                          f"{scenarios[0].name.split('#')[0]}#K (validation: #vK)", file=str(path_or_name))
    return scenarios[0]


def load_scenarios(path_or_name: str | Path, n_joints: int = 5) -> list[Scenario]:
    """A scenario file's one scenario; or of a family file ``NAME``: its training members, ``NAME#K`` or
    ``NAME#vK`` one member, ``NAME#validation`` its validation members."""
    text = str(path_or_name)
    base, member = text.rsplit("#", 1) if "#" in text else (text, None)
    path = find_config(base, "scenarios", "no such scenario file")
    sec = Section(read_yaml(path), str(path))
    if sec.has("family"):
        from exort.research.family import members

        return members(sec, path, member)
    if member is not None:
        raise ConfigError(f"not a scenario family, so it has no member #{member}", file=str(path))
    return [_read_scenario(sec, path, n_joints)]


def _read_scenario(sec: Section, path: Path, n_joints: int) -> Scenario:
    name = sec.take("name", str, path.stem)
    description = sec.take("description", str, "")
    duration, rate, plant_rate = read_rates(sec)
    init = sec.section("initial", {})
    q0 = init.vector("q", n_joints, np.zeros(n_joints))
    dq0 = init.vector("dq", n_joints, np.zeros(n_joints))
    init.done()
    ref_sec = sec.section("reference")
    wave = _sinusoid(ref_sec, n_joints)
    ref_sec.done()
    disturbance: Sinusoid | None = None
    d_start = 0.0
    if sec.has("disturbance"):
        d = sec.section("disturbance")
        disturbance = _sinusoid(d, n_joints)
        d_start = d.number("start", 0.0, lo=0.0)
        d.done()
    step_torque = step_start = None
    if sec.has("step_load"):
        st = sec.section("step_load")
        step_torque = st.vector("torque", n_joints)
        step_start = st.vector("start", n_joints)
        st.require("start", step_start, 0.0)
        st.done()
    hand_force = None
    hf_start = 0.0
    if sec.has("hand_force"):
        hf = sec.section("hand_force")
        hand_force = hf.vector("force", 3)
        hf_start = hf.number("start", 0.0, lo=0.0)
        hf.done()
    plant = sec.section("plant", {})
    length_scale = plant.number("length_scale", 1.0, lo=0.1, hi=10.0)
    mass_scale = plant.number("mass_scale", 1.0, lo=0.1, hi=10.0)
    com_scale = plant.number("com_scale", None, lo=0.1, hi=10.0)
    payload = plant.number("payload", 0.0, lo=0.0, hi=20.0)
    integrator = cast(Integrator, plant.choice("integrator", INTEGRATORS, DEFAULT_INTEGRATOR))
    delay = plant.take("actuation_delay_cycles", int, 0)
    if delay < 0:
        raise plant.error("actuation_delay_cycles", f"must be >= 0, got {delay}")
    plant.done()
    sensors = sec.section("sensors", {})
    sensing = sensor_options(sensors)
    sensors.done()
    sec.done()
    if not np.isfinite(wave.value(0.0)).all():
        raise ConfigError("reference is not finite", file=str(path), key="reference")
    return Scenario(
        name=name, source=str(path), description=description, duration=duration, rate_hz=rate,
        plant_rate_hz=plant_rate, q0=q0, dq0=dq0, reference_wave=wave, disturbance=disturbance,
        disturbance_start=d_start, step_torque=step_torque, step_start=step_start, hand_force=hand_force,
        hand_force_start=hf_start,
        length_scale=length_scale, mass_scale=mass_scale, com_scale=com_scale, payload=payload,
        actuation_delay_cycles=delay, plant_integrator=integrator, **sensing,
    )
