"""Scenario families (``configs/scenarios/<family>.yaml`` with a ``family:`` key): seeded members.

A family file gives ranges; member K is a ``Scenario`` drawn from them by a generator seeded with
(seed, 0, K) for the training members ``NAME#K`` and (seed, 1, K) for the held-out validation members
``NAME#vK``, which tuning never sees. So a member is the same on every machine and for every command.
Member K is of kind ``kinds[K % len(kinds)]``; every member draws its reference, a kind also draws:

- ``step_load``: per joint a step of ±U(torque) N·m; the starts, in a random joint order, lie in ``start``
  at least ``spacing`` s apart (uniform among such sets, then snapped to the control period);
- ``payload``: U(payload) kg at the hand;  ``model_error``: masses × U(mass_scale), lengths × U(length_scale);
- ``fast_reference``: ω from ``fast_omega`` instead of ``omega``;
- ``sensing``: noise σ_q ~ U(noise_q) rad, σ_q̇ ~ U(noise_dq) rad/s, and an actuation delay of
  U{delay_cycles} control periods.

The reference q_d = c + A sin(ω t + φ) stays inside each joint's range of motion (the robot config's
``position_limits``) less ``range_margin`` of it at each end, with A ω ≤ ``speed_share`` × the joint's
velocity limit; the member starts on it (q₀ = q_d(0), q̇₀ = q̇_d(0)). Units: s, rad, rad/s, N·m, kg.
Start-up/offline only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exort.model import RobotModel
from exort.research.scenario import AnalyticReference, Scenario, Sinusoid, read_rates
from hal.config_section import Section
from hal.errors import ConfigError

KINDS = ("step_load", "payload", "model_error", "fast_reference", "sensing")

Range = tuple[float, float]


def _range(sec: Section, key: str, lo: float, hi: float, *, whole: bool = False) -> Range:
    """A ``[low, high]`` pair within [lo, hi], low <= high (whole numbers when ``whole``)."""
    pair = sec.take(key, list)
    kind = (int,) if whole else (int, float)
    if (len(pair) != 2 or not all(isinstance(v, kind) and not isinstance(v, bool) for v in pair)
            or not lo <= pair[0] <= pair[1] <= hi):
        raise sec.error(key, f"must be [low, high] of {'whole ' if whole else ''}numbers with {lo:g} <= low <= "
                             f"high <= {hi:g}, got {pair}")
    return float(pair[0]), float(pair[1])


@dataclass(frozen=True)
class Family:
    """A family file's ranges (see the module docstring); ``member(k)`` and ``validation(k)`` draw members."""

    name: str
    source: str
    description: str
    seed: int
    members: int
    validation_members: int
    duration: float
    rate_hz: float
    plant_rate_hz: float
    kinds: tuple[str, ...]
    omega: Range
    fast_omega: Range
    range_margin: float
    speed_share: float
    step_torque: Range
    step_start: Range
    step_spacing: float
    payload: Range
    mass_scale: Range
    length_scale: Range
    noise_q: Range
    noise_dq: Range
    delay_cycles: tuple[int, int]

    def member(self, k: int, robot: RobotModel) -> Scenario:
        """Training member ``NAME#k``."""
        return self._draw(k, 0, robot)

    def validation(self, k: int, robot: RobotModel) -> Scenario:
        """Held-out member ``NAME#vk``."""
        return self._draw(k, 1, robot)

    def _draw(self, k: int, stream: int, robot: RobotModel) -> Scenario:
        count = self.members if stream == 0 else self.validation_members
        prefix = "v" if stream else ""
        if not 0 <= k < count:
            raise ConfigError(f"no member {self.name}#{prefix}{k}: the family has {count} (#{prefix}0 to "
                              f"#{prefix}{count - 1})", file=self.source)
        rng = np.random.default_rng([self.seed, stream, k])
        kind = self.kinds[k % len(self.kinds)]
        omega = float(rng.uniform(*(self.fast_omega if kind == "fast_reference" else self.omega)))
        wave = self._reference(rng, omega, robot)
        start = AnalyticReference(wave, 1.0 / self.rate_hz).sample(0.0)
        sc = Scenario(
            name=f"{self.name}#{prefix}{k}", source=f"{self.source}#{prefix}{k}", description="",
            duration=self.duration, rate_hz=self.rate_hz, plant_rate_hz=self.plant_rate_hz, q0=start.q,
            dq0=start.dq, reference_wave=wave, seed=int(rng.integers(2**31)),
        )
        sc = self._kind(sc, kind, rng, robot.n)
        return sc.replace(description=f"{self.name} {kind} member: {describe(sc)}")

    def _reference(self, rng: np.random.Generator, omega: float, robot: RobotModel) -> Sinusoid:
        lo, hi = robot.position_limits[:, 0], robot.position_limits[:, 1]
        margin = self.range_margin * (hi - lo)
        a_max = np.minimum((hi - lo) / 2 - margin, self.speed_share * robot.velocity_limit / omega)
        amplitude = rng.uniform(0.3, 1.0, robot.n) * a_max
        centre = rng.uniform(lo + margin + amplitude, hi - margin - amplitude)
        return Sinusoid(amplitude, omega, rng.uniform(0.0, 2 * math.pi, robot.n), centre)

    def _kind(self, sc: Scenario, kind: str, rng: np.random.Generator, n: int) -> Scenario:
        if kind == "step_load":
            torque = rng.uniform(*self.step_torque, n) * rng.choice([-1.0, 1.0], n)
            slack = self.step_start[1] - self.step_start[0] - (n - 1) * self.step_spacing
            if slack < 0:
                raise ConfigError(f"{n} steps {self.step_spacing:g} s apart do not fit in step_load.start "
                                  f"{list(self.step_start)}", file=self.source, key="step_load.spacing")
            onsets = self.step_start[0] + np.sort(rng.uniform(0.0, slack, n)) + self.step_spacing * np.arange(n)
            start = np.round(onsets[rng.permutation(n)] * self.rate_hz) / self.rate_hz
            return sc.replace(step_torque=torque, step_start=start)
        if kind == "payload":
            return sc.replace(payload=float(rng.uniform(*self.payload)))
        if kind == "model_error":
            return sc.replace(mass_scale=float(rng.uniform(*self.mass_scale)),
                              length_scale=float(rng.uniform(*self.length_scale)))
        if kind == "sensing":
            return sc.replace(noise_q=float(rng.uniform(*self.noise_q)), noise_dq=float(rng.uniform(*self.noise_dq)),
                              actuation_delay_cycles=int(rng.integers(self.delay_cycles[0], self.delay_cycles[1] + 1)))
        return sc  # fast_reference: the faster ω is all


def describe(sc: Scenario) -> str:
    """One line of what a member draws beyond its reference."""
    w = sc.reference_wave
    parts = [f"ω {w.omega:.3g} rad/s"]
    if sc.step_torque is not None and sc.step_start is not None:
        steps = zip(sc.step_torque, sc.step_start, strict=True)
        parts.append("steps " + ", ".join(f"{tq:+.2f} N·m at {t0:.3f} s" for tq, t0 in steps))
    if sc.payload:
        parts.append(f"payload {sc.payload:.3f} kg")
    if sc.mass_scale != 1.0 or sc.length_scale != 1.0:
        parts.append(f"mass ×{sc.mass_scale:.3f}, length ×{sc.length_scale:.3f}")
    if sc.noise_q or sc.noise_dq or sc.actuation_delay_cycles:
        parts.append(f"noise {sc.noise_q:.2g} rad, {sc.noise_dq:.2g} rad/s, delay {sc.actuation_delay_cycles} cycles")
    return "; ".join(parts)


def read_family(sec: Section, path: Path) -> Family:
    """The family of a scenario file's top section (it has the ``family`` key). Errors name the file and key."""
    name = sec.take("family", str)
    ref = sec.section("reference")
    steps = sec.section("step_load")
    sensing = sec.section("sensing")
    kinds = tuple(sec.take("kinds", list, list(KINDS)))
    if not kinds or any(k not in KINDS for k in kinds):
        raise sec.error("kinds", f"must be a non-empty list of {', '.join(KINDS)}, got {list(kinds)}")
    delay = _range(sensing, "delay_cycles", 0, 100, whole=True)
    duration, rate_hz, plant_rate_hz = read_rates(sec)
    fam = Family(
        name=name, source=str(path), description=sec.take("description", str, ""),
        seed=sec.integer("seed", lo=0, hi=2**32 - 1), members=sec.integer("members", lo=1, hi=100_000),
        validation_members=sec.integer("validation", lo=0, hi=100_000),
        duration=duration, rate_hz=rate_hz, plant_rate_hz=plant_rate_hz, kinds=kinds,
        omega=_range(ref, "omega", 1e-3, 100.0), fast_omega=_range(ref, "fast_omega", 1e-3, 100.0),
        range_margin=ref.number("range_margin", lo=0.0, hi=0.45),
        speed_share=ref.number("speed_share", lo=1e-3, hi=1.0),
        step_torque=_range(steps, "torque", 0.0, 1e3), step_start=_range(steps, "start", 0.0, 1e6),
        step_spacing=steps.number("spacing", 0.0, lo=0.0),
        payload=_range(sec, "payload", 0.0, 20.0), mass_scale=_range(sec, "mass_scale", 0.1, 10.0),
        length_scale=_range(sec, "length_scale", 0.1, 10.0), noise_q=_range(sensing, "noise_q", 0.0, 1.0),
        noise_dq=_range(sensing, "noise_dq", 0.0, 10.0), delay_cycles=(int(delay[0]), int(delay[1])),
    )
    for part in (ref, steps, sensing, sec):
        part.done()
    return fam


def members(sec: Section, path: Path, member: str | None) -> list[Scenario]:
    """The members of the family file ``path`` (top section ``sec``) that ``member`` names: None, all training
    members; ``K`` or ``vK``, one; ``validation``, every validation member. For the shipped robot."""
    from exort.model import load_robot

    fam = read_family(sec, path)
    robot = load_robot()
    if member is None:
        return [fam.member(k, robot) for k in range(fam.members)]
    if member == "validation":
        return [fam.validation(k, robot) for k in range(fam.validation_members)]
    held_out = member.startswith("v")
    digits = member[1:] if held_out else member
    if not digits.isdigit():
        raise ConfigError(f"no member #{member}: name one as #K, #vK or #validation", file=str(path))
    return [(fam.validation if held_out else fam.member)(int(digits), robot)]
