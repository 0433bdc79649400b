"""Loading ``configs/safety/*.yaml`` and building the safety supervisor for a robot and a patient.

The per-joint limits combine the robot (mechanical limits, velocity, peak / continuous torque, torque
rate) and the patient profile (range of motion, maximum velocity); the YAML adds the margins, the
monitor thresholds, the reaction per cause and the stop-law parameters. Every error names the file and
the key (``exort.config.Section``). Start-up only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exort.config import read_yaml
from exort.loop.stop_laws import RuckigStopLaw, StopSettings
from exort.model import RobotModel
from exort.paths import CONFIG_DIR, find_config
from hal.config_section import Section
from hal.errors import ConfigError
from hal.types import FloatArray
from safety.events import EventLog
from safety.interaction import InteractionMonitor, InteractionSettings
from safety.limits import LimitSet
from safety.monitors import BackgroundFaults, MonitorSettings
from safety.reactions import Cause, Reaction, check_reactions
from safety.supervisor import SafetySupervisor, SupervisorConfig

DEFAULT_SAFETY = CONFIG_DIR / "safety" / "default.yaml"
#: monitors.tracking_error [rad] at least (below it, encoder noise and a reference's own lag trip it); at most
#: half of each joint's mechanical range (``check_thresholds``)
TRACKING_ERROR_MIN = 0.01
#: monitors.stall_periods × the control period [s] at most: a loop away longer is never an overrun
STALL_MAX_S = 1.0


@dataclass(frozen=True)
class SafetyConfig:
    """A parsed safety config (independent of robot and patient)."""

    source: str
    rom_margin: float
    patient_velocity_factor: float
    thermal_time_at_peak: float
    supervisor: SupervisorConfig
    stop: StopSettings
    observer_bandwidth_hz: float = 20.0
    interaction: InteractionSettings = field(default_factory=InteractionSettings)


def load_safety(path: str | Path = DEFAULT_SAFETY) -> SafetyConfig:
    """Parse a safety YAML. Raises ConfigError naming the file and key."""
    p = find_config(path, "safety", "no such safety config")
    sec = Section(read_yaml(p), str(p))
    lim = sec.section("limits", {})
    rom_margin = lim.number("rom_margin", 0.05, lo=0.0, hi=0.2)
    vel_factor = lim.number("patient_velocity_factor", 1.5, lo=1.0, hi=3.0)
    thermal = lim.number("thermal_time_at_peak", 2.0, lo=0.1, hi=30.0)
    lim.done()
    mon = sec.section("monitors", {})
    d = MonitorSettings()
    monitors = MonitorSettings(
        rom_outward_velocity=mon.number("rom_outward_velocity", d.rom_outward_velocity, lo=0.0, hi=0.2),
        tracking_error=mon.number("tracking_error", 0.2, lo=TRACKING_ERROR_MIN),  # at most: check_thresholds
        # a saturation that may last longer than the actuator holds its peak is only ever caught by the thermal
        # fold-back
        saturation_time=mon.number("saturation_time", d.saturation_time, lo=0.0, hi=thermal),
        torque_rate_jump_factor=mon.number("torque_rate_jump_factor", d.torque_rate_jump_factor, lo=1.0, hi=10.0),
        stale_cycles=mon.integer("stale_cycles", d.stale_cycles, lo=1, hi=100),
        frozen_velocity=mon.number("frozen_velocity", d.frozen_velocity, lo=0.0, hi=0.5),
        overrun_streak=mon.integer("overrun_streak", d.overrun_streak, lo=1, hi=100),
        stall_periods=mon.integer("stall_periods", d.stall_periods, lo=2, hi=100_000),
    )
    mon.done()
    arming = sec.integer("arming_cycles", 20, lo=1, hi=100000)
    st = sec.section("stop", {})
    # each key is checked here (the ConfigError names it), more narrowly than StopSettings checks itself
    stop_time = st.number("stop_time", 0.3, lo=1e-3, hi=5.0)
    plan_fraction = st.number("plan_fraction", 0.8, lo=0.05, hi=1.0)
    max_acceleration = _scalar_or_list(st, "max_acceleration", 10.0)
    max_jerk = _scalar_or_list(st, "max_jerk", 200.0)
    hold_bandwidth_hz = st.number("hold_bandwidth_hz", 8.0, lo=0.1, hi=100.0)
    damping_ratio = st.number("damping_ratio", 1.0, lo=0.1, hi=10.0)
    yield_fraction = st.number("yield_fraction", 0.25, lo=0.01, hi=1.0)
    st.done()
    try:
        stop = StopSettings(stop_time=stop_time, plan_fraction=plan_fraction, max_acceleration=max_acceleration,
                            max_jerk=max_jerk, hold_bandwidth_hz=hold_bandwidth_hz, damping_ratio=damping_ratio,
                            yield_fraction=yield_fraction)
    except ValueError as exc:
        raise ConfigError(str(exc), file=str(p), key="stop") from None
    isec = sec.section("interaction", {})
    observer_hz = isec.number("observer_bandwidth_hz", 20.0, lo=1.0, hi=100.0)
    di = InteractionSettings()
    interaction = InteractionSettings(
        window=isec.number("window", di.window, lo=0.001, hi=1.0),
        catch_velocity=isec.number("catch_velocity", di.catch_velocity, lo=0.0, hi=5.0),
        catch_torque=isec.number("catch_torque", di.catch_torque, lo=0.1, hi=50.0),
        catch_rate=isec.number("catch_rate", di.catch_rate, lo=1.0, hi=10_000.0),
    )
    isec.done()
    rsec = sec.section("reactions", {})
    reactions: dict[Cause, Reaction] = {}
    causes = {c.value for c in Cause}
    for key in list(rsec.data):
        if key not in causes:
            raise rsec.error(str(key), f"unknown cause; causes: {', '.join(sorted(causes))}")
        reactions[Cause(key)] = Reaction(rsec.choice(key, [r.value for r in Reaction]))
    rsec.done()
    sec.done()
    try:
        check_reactions(reactions)
    except ValueError as exc:
        raise ConfigError(str(exc), file=str(p), key="reactions") from None
    return SafetyConfig(
        str(p), rom_margin, vel_factor, thermal,
        SupervisorConfig(monitors=monitors, reactions=reactions, arming_cycles=arming), stop, observer_hz,
        interaction,
    )


def _scalar_or_list(sec: Section, key: str, default: float) -> float | tuple[float, ...]:
    """One number for every joint or a list of one per joint (its length is checked by ``build_supervisor``,
    which knows the joints), each finite and > 0."""
    value = sec.take(key, (float, list), default)
    if isinstance(value, float):
        if not (np.isfinite(value) and value > 0):
            raise sec.error(key, f"must be finite and > 0, got {value}")
        return value
    out = sec.numbers(key, value)
    for i, x in enumerate(out):
        if not x > 0:
            raise sec.error(f"{key}[{i}]", f"must be finite and > 0, got {x}")
    return tuple(out)


def _check_joint_count(cfg: SafetyConfig, n: int) -> None:
    """A per-joint ``stop`` list has 1 or ``n`` entries (one broadcast to every joint, or one per joint)."""
    for key in ("max_acceleration", "max_jerk"):
        value = getattr(cfg.stop, key)
        if isinstance(value, tuple) and len(value) not in (1, n):
            raise ConfigError(f"expected 1 or {n} numbers, got {len(value)}", file=cfg.source, key=f"stop.{key}")


def check_position_quantum(
    cfg: SafetyConfig, quantum: Sequence[float], joint_names: Sequence[str], rate_hz: float, *, file: str, key: str,
) -> None:
    """Refuse a position quantum [rad] per joint (an encoder's step) that the frozen-sensor monitor would read
    as a frozen sensor on a slowly moving joint at the control rate ``rate_hz`` [Hz]
    (``MonitorSettings.frozen_quantum_limit``). Only for joints whose velocity is measured apart from q (a
    velocity differentiated from q is 0 while q repeats, so the check cannot misfire there).

    Raises:
        ConfigError: naming ``file`` and ``key`` (where the quantum comes from), the joint, the quantum, the
            limit and the two safety keys that would accept it.
    """
    mon = cfg.supervisor.monitors
    period = 1.0 / rate_hz
    limit = mon.frozen_quantum_limit(period)
    for joint, step in zip(joint_names, quantum, strict=True):
        r = abs(step)
        if r <= limit:
            continue
        fixes = f"monitors.frozen_velocity >= {r / (mon.stale_cycles * period):.3g} rad/s"
        if mon.frozen_velocity > 0:
            fixes = f"monitors.stale_cycles >= {math.ceil(r / (mon.frozen_velocity * period))} or " + fixes
        raise ConfigError(
            f"{joint}: a position quantum of {r:.3g} rad is coarser than the frozen-sensor monitor of {cfg.source} "
            f"allows at {rate_hz:g} Hz ({mon.stale_cycles} repeats × {mon.frozen_velocity:g} rad/s × "
            f"{period * 1e3:g} ms = {limit:.3g} rad): the arm moving slowly would read as a frozen sensor "
            f"(stale_state). Use a finer encoder, or set {fixes} in the safety config",
            file=file, key=key,
        )


def check_thresholds(cfg: SafetyConfig, robot: RobotModel, period_s: float) -> None:
    """Refuse the thresholds whose range depends on the robot or the control period: ``tracking_error`` at most
    half of each joint's mechanical range (a larger bound would let the arm cross half its range away from the
    reference unseen), ``stall_periods`` at most ``STALL_MAX_S`` of periods.

    Raises:
        ConfigError: naming the file, the key, the joint that bounds it, the value and the range.
    """
    mon = cfg.supervisor.monitors
    span = robot.position_limits[:, 1] - robot.position_limits[:, 0]
    bound = np.broadcast_to(np.asarray(mon.tracking_error, dtype=float), (robot.n,))
    bad = np.flatnonzero(bound > 0.5 * span)
    if bad.size:
        j = int(bad[np.argmin(span[bad])])
        raise ConfigError(f"{robot.joint_names[j]}: {bound[j]:g} rad is outside [{TRACKING_ERROR_MIN:g}, "
                          f"{0.5 * span[j]:.4g}] rad, half the joint's mechanical range ({span[j]:.4g} rad): the "
                          f"monitor could not trip in time", file=cfg.source, key="monitors.tracking_error")
    most = math.floor(STALL_MAX_S / period_s + 1e-9)
    if mon.stall_periods > most:
        raise ConfigError(f"{mon.stall_periods} periods is outside [2, {most}] periods at {1 / period_s:g} Hz "
                          f"({STALL_MAX_S:g} s): a loop away that long is a stall, never an overrun",
                          file=cfg.source, key="monitors.stall_periods")


def joint_limits(cfg: SafetyConfig, robot: RobotModel, rom: FloatArray | None,
                 patient_velocity: FloatArray | None) -> LimitSet:
    """The per-joint limits for ``robot`` and a patient's range of motion (n, 2) and maximum velocity."""
    velocity = robot.velocity_limit.copy()
    if patient_velocity is not None:
        velocity = np.minimum(velocity, cfg.patient_velocity_factor * np.asarray(patient_velocity, dtype=float))
    try:
        return LimitSet.from_arrays(
            robot.joint_names, position_limits=robot.position_limits, rom=rom, rom_margin=cfg.rom_margin,
            velocity_max=velocity, torque_peak=robot.torque_peak, torque_continuous=robot.torque_continuous,
            thermal_time_at_peak=cfg.thermal_time_at_peak, torque_rate_max=robot.torque_rate_limit,
        )
    except ConfigError as exc:
        raise ConfigError(str(exc), file=cfg.source) from None


def build_supervisor(
    cfg: SafetyConfig,
    robot: RobotModel,
    period_s: float,
    *,
    rom: FloatArray | None = None,
    patient_velocity: FloatArray | None = None,
    interaction_limit: FloatArray | None = None,
    log: EventLog | None = None,
    background: BackgroundFaults | None = None,
) -> SafetySupervisor:
    """The supervisor with its stop law and limiter for ``robot`` at ``period_s``, and the interaction
    monitors when a patient's ``interaction_limit`` [N·m per joint] is given."""
    _check_joint_count(cfg, robot.n)
    check_thresholds(cfg, robot, period_s)
    limits = joint_limits(cfg, robot, rom, patient_velocity)
    law = RuckigStopLaw(robot, period_s, cfg.stop)
    interaction = (None if interaction_limit is None
                   else InteractionMonitor(interaction_limit, cfg.interaction, period_s))
    return SafetySupervisor(limits, period_s, law, config=cfg.supervisor, log=log, background=background,
                            interaction=interaction)
