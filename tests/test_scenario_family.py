"""The scenario family (``configs/scenarios/rehab_family.yaml``): members are a function of the seed, stay inside
the file's ranges and the human range of motion, a step load acts exactly from its stated time, and an actuation
delay delays by exactly its stated cycles."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.sim_backend.build import make_plant
from exort.config import read_yaml
from exort.model import RobotModel
from exort.paths import find_config
from exort.research.family import Family, read_family
from exort.research.scenario import Scenario, build_plant, load_scenario, load_scenarios
from hal.config_section import Section
from hal.errors import ConfigError


@pytest.fixture(scope="module")
def family() -> Family:
    path = find_config("rehab_family", "scenarios", "missing")
    return read_family(Section(read_yaml(path), str(path)), path)


def _fields(sc: Scenario) -> dict[str, object]:
    return {f.name: (v.tolist() if isinstance(v, np.ndarray) else v) for f in dataclasses.fields(sc)
            for v in [getattr(sc, f.name)] if f.name != "reference_wave"} | {
        "wave": [getattr(sc.reference_wave, k).tolist() for k in ("amplitude", "phase", "offset")]
        + [sc.reference_wave.omega]}


def _within(x: float | np.ndarray, pair: tuple[float, float]) -> bool:
    return bool(np.all((pair[0] <= np.asarray(x)) & (np.asarray(x) <= pair[1])))


def _check_member(fam: Family, sc: Scenario, kind: str, robot: RobotModel) -> None:
    w = sc.reference_wave
    lo, hi = robot.position_limits[:, 0], robot.position_limits[:, 1]
    margin = fam.range_margin * (hi - lo)
    assert np.all(w.offset - w.amplitude >= lo + margin - 1e-12)
    assert np.all(w.offset + w.amplitude <= hi - margin + 1e-12)
    assert np.all(w.amplitude * w.omega <= fam.speed_share * robot.velocity_limit + 1e-12) and np.all(w.amplitude > 0)
    assert _within(w.omega, fam.fast_omega if kind == "fast_reference" else fam.omega)
    np.testing.assert_allclose(sc.q0, w.value(0.0))
    assert sc.duration == fam.duration and sc.rate_hz == fam.rate_hz
    loads = sc.step_torque is not None
    assert loads is (kind == "step_load")
    if loads:
        assert sc.step_start is not None
        assert _within(np.abs(sc.step_torque), fam.step_torque) and _within(sc.step_start, fam.step_start)
        np.testing.assert_allclose(sc.step_start * sc.rate_hz, np.round(sc.step_start * sc.rate_hz), atol=1e-9)
        assert np.all(np.diff(np.sort(sc.step_start)) >= fam.step_spacing - 1 / sc.rate_hz)
    assert (sc.payload > 0) is (kind == "payload") and _within(sc.payload, fam.payload)
    if kind == "model_error":
        assert _within(sc.mass_scale, fam.mass_scale) and _within(sc.length_scale, fam.length_scale)
    else:
        assert sc.mass_scale == sc.length_scale == 1.0
    if kind == "sensing":
        assert _within(sc.noise_q, fam.noise_q) and _within(sc.noise_dq, fam.noise_dq)
        assert fam.delay_cycles[0] <= sc.actuation_delay_cycles <= fam.delay_cycles[1]
    else:
        assert sc.noise_q == sc.noise_dq == 0.0 and sc.actuation_delay_cycles == 0


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(0, 9), held_out=st.booleans())
def test_members_are_deterministic_for_a_seed_and_inside_the_ranges(family: Family, robot: RobotModel, seed: int,
                                                                    k: int, held_out: bool) -> None:
    fam = dataclasses.replace(family, seed=seed, validation_members=10)
    draw = fam.validation if held_out else fam.member
    first = draw(k, robot)
    assert _fields(first) == _fields(draw(k, robot))
    _check_member(fam, first, fam.kinds[k % len(fam.kinds)], robot)
    other = fam.member(k, robot) if held_out else fam.validation(k, robot)
    assert _fields(other) != _fields(first)  # the held-out stream is not the training one


def test_members_load_by_name_and_every_command_can_name_them(family: Family) -> None:
    assert [s.name for s in load_scenarios("rehab_family")] == [f"rehab_family#{k}" for k in range(family.members)]
    held = load_scenarios("rehab_family#validation")
    assert [s.name for s in held] == [f"rehab_family#v{k}" for k in range(family.validation_members)]
    assert _fields(load_scenario("rehab_family#v1")) == _fields(held[1])
    for bad, said in (("rehab_family", "name one"), ("rehab_family#10", "no member rehab_family#10"),
                      ("rehab_family#x", "no member #x"), ("paper_s1#0", "not a scenario family")):
        with pytest.raises(ConfigError, match=said):
            load_scenario(bad)


def test_a_step_load_acts_exactly_from_its_stated_time(robot: RobotModel) -> None:
    """The earliest step alone acts in the first plant sub-step at its start: across that sub-step the loaded and
    the unloaded plant differ by h M⁻¹ τ_load in q̇; in the sub-step before it they do not differ at all."""
    member = load_scenario("rehab_family#0")
    assert member.step_torque is not None and member.step_start is not None
    j = int(np.argmin(member.step_start))
    plants = [build_plant(m, robot) for m in (member, member.replace(step_torque=None, step_start=None))]
    start_tick = round(member.step_start[j] * member.plant_rate_hz)
    q = member.reference_wave.value(member.step_start[j])
    for p in plants:
        p.reset(q, np.zeros(robot.n))
        p.ticks = start_tick - 1
    h = plants[0].h
    tau = robot.gravity(q)
    for p in plants:
        p.step(tau, h)
    np.testing.assert_array_equal(plants[0].dq, plants[1].dq)
    before = plants[0].dq.copy()
    for p in plants:
        p.step(tau, h)
    load = np.zeros(robot.n)
    load[j] = member.step_torque[j]
    m = plants[0]._mass(plants[0].q - h * plants[0].dq)  # M at the state the sub-step started from
    np.testing.assert_allclose(plants[0].dq - plants[1].dq, h * np.linalg.solve(m, load), rtol=1e-9, atol=1e-15)
    assert not np.array_equal(plants[0].dq, before)


@settings(max_examples=10, deadline=None)
@given(delay=st.integers(1, 3), commands=st.lists(st.floats(-5.0, 5.0), min_size=8, max_size=20))
def test_an_actuation_delay_delays_by_its_stated_cycles(robot: RobotModel, delay: int, commands: list[float]) -> None:
    """A plant with a delay of d control periods, commanded u₀, u₁, ..., moves exactly as an undelayed plant
    commanded 0 (d times), u₀, u₁, ...; its ``tau_applied`` is the command of d periods before."""
    period, rate = 1e-3, 5000.0
    us = [np.full(robot.n, c) + robot.gravity(np.zeros(robot.n)) for c in commands]
    delayed = make_plant(robot, rate_hz=rate, actuation_delay=delay * period)
    plain = make_plant(robot, rate_hz=rate)
    for k, u in enumerate(us):
        delayed.step(u, period)
        plain.step(us[k - delay] if k >= delay else np.zeros(robot.n), period)
        np.testing.assert_array_equal(delayed.q, plain.q)
        np.testing.assert_array_equal(delayed.tau_applied, plain.tau_applied)


@settings(max_examples=15, deadline=None)
@given(delay_steps=st.integers(1, 12),
       commands=st.lists(st.tuples(st.floats(-5.0, 5.0), st.integers(1, 15)), min_size=4, max_size=20))
def test_a_delayed_command_acts_its_delay_after_it_is_given_whatever_the_steps(
        robot: RobotModel, delay_steps: int, commands: list[tuple[float, int]]) -> None:
    """Commands held for different numbers of sub-steps (a late cycle holds one for several periods, a short
    delay ends inside a step): each acts from exactly ``delay_steps`` sub-steps after its step began until the
    next one does, as an undelayed plant stepped one sub-step at a time with the command acting then shows."""
    rate = 5000.0
    h = 1.0 / rate
    delayed = make_plant(robot, rate_hz=rate, actuation_delay=delay_steps * h)
    plain = make_plant(robot, rate_hz=rate)
    given_at: list[tuple[int, np.ndarray]] = []  # (first sub-step it acts in, command)
    tick = 0
    for c, steps in commands:
        u = np.full(robot.n, c) + robot.gravity(np.zeros(robot.n))
        given_at.append((tick + delay_steps, u))
        delayed.step(u, steps * h)
        for _ in range(steps):
            acting = [v for start, v in given_at if start <= tick]
            plain.step(acting[-1] if acting else np.zeros(robot.n), h)
            tick += 1
        np.testing.assert_array_equal(delayed.q, plain.q)
        np.testing.assert_array_equal(delayed.tau_applied, plain.tau_applied)


def test_a_sensing_member_builds_its_plant_with_its_delay(robot: RobotModel) -> None:
    member = load_scenario("rehab_family#4")
    plant = build_plant(member, robot)
    assert member.actuation_delay_cycles >= 1
    assert plant.delay_steps == member.actuation_delay_cycles * round(member.plant_rate_hz / member.rate_hz)
    assert math.isclose(plant.noise_q, member.noise_q)


def test_a_scenario_file_gives_step_loads_and_an_actuation_delay(tmp_path: Path) -> None:
    base = find_config("paper_s1", "scenarios", "missing").read_text()
    extra = "step_load:\n  torque: [0.0, 0.0, 0.0, 3.0, -1.5]\n  start: [0.0, 0.0, 0.0, 6.5, 7.25]\n"
    good = tmp_path / "loaded.yaml"
    good.write_text(base.replace("  payload: 0.0", "  payload: 0.0\n  actuation_delay_cycles: 2") + extra)
    sc = load_scenario(good)
    assert sc.actuation_delay_cycles == 2 and sc.has_joint_torque
    np.testing.assert_array_equal(sc.disturbance_torque(6.4), np.zeros(5))
    np.testing.assert_array_equal(sc.disturbance_torque(7.0), [0.0, 0.0, 0.0, 3.0, 0.0])
    np.testing.assert_array_equal(sc.disturbance_torque(7.25), [0.0, 0.0, 0.0, 3.0, -1.5])
    bad = tmp_path / "bad.yaml"
    bad.write_text(base + extra.replace("6.5", "-1.0"))
    with pytest.raises(ConfigError, match=r"bad.yaml.*step_load.*start"):
        load_scenario(bad)


def test_exort_tune_takes_a_family_for_its_training_members(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``exort tune rehab_family --validate rehab_family#v0``: every training member, and the held-out one."""
    import exort.research.tuning
    from exort.cli import main

    seen: dict[str, list[str]] = {}

    def fake_tune(name: str, scenarios: list[Scenario], validation: Scenario | None, **_: object) -> None:
        seen["train"] = [s.name for s in scenarios]
        seen["validation"] = [validation.name] if validation is not None else []
        raise KeyboardInterrupt  # stop before any simulation: exit 130

    monkeypatch.setattr(exort.research.tuning, "tune", fake_tune)
    argv = ["tune", "rehab_family", "--controller", "pd_gravity", "--validate", "rehab_family#v0",
            "--out", str(tmp_path / "pd.yaml"), "--workers", "1"]
    assert main(argv) == 130
    assert seen == {"train": [f"rehab_family#{k}" for k in range(10)], "validation": ["rehab_family#v0"]}
