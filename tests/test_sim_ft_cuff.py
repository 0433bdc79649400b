"""The simulator's F/T cuff sensor (``drivers.sim_backend.ft_sensor``): what a cuff transmits of the simulated
patient's torque, its noise deterministic for a seed, and the deploy config's refusals naming the file and the
key (in a session: tests/test_interaction_session.py)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from drivers.ft_cuff import CuffMount, lowpass_pole
from drivers.sim_backend.factory import plan_sim
from drivers.sim_backend.ft_sensor import TRANSMIT_RCOND, SimFtCuff, SimSensorSpec, SimulatedCuffSensor
from exort.model import load_robot
from hal.config_section import Section
from hal.errors import ConfigError
from hal.factory import DriverRequest

ROBOT = load_robot()
ROTATION, ELBOW, PRONATION = 2, 3, 4


def poses(elbow: tuple[float, float]) -> st.SearchStrategy[np.ndarray]:
    lim = ROBOT.position_limits.copy()
    lim[1] = (-0.5, 1.2)  # shoulder abduction away from 90°, where the shoulder's own axes line up
    lim[ELBOW] = elbow
    return st.tuples(*[st.floats(float(lo), float(hi)) for lo, hi in lim]).map(np.array)


torques = st.lists(st.floats(-20.0, 20.0), min_size=5, max_size=5).map(np.array)


@settings(max_examples=60, deadline=None)
@given(q=poses((0.3, 2.53)), tau=torques)
def test_away_from_singular_poses_the_noiseless_sensor_reproduces_the_patients_torque(q: np.ndarray,
                                                                                      tau: np.ndarray) -> None:
    cuff = SimFtCuff(ROBOT.model, SimSensorSpec(cutoff_hz=None), 1e-3)
    sv = np.linalg.svd(cuff.processing.jacobian(q), compute_uv=False)
    assume(sv[-1] > 2 * TRANSMIT_RCOND * sv[0])
    assert np.allclose(cuff.torque(q, q, tau), tau, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(q=poses((0.0, 0.0)), tau=torques)
def test_with_the_elbow_extended_the_cuff_cannot_transmit_opposite_rotation_and_pronation_torques(
        q: np.ndarray, tau: np.ndarray) -> None:
    """Shoulder rotation and pronation then turn about one line: u = (e_rot − e_pron)/√2 spans the null space of
    J_S, the sensor reads no wrench for it, and it sees τ_p without its component along u."""
    cuff = SimFtCuff(ROBOT.model, SimSensorSpec(cutoff_hz=None), 1e-3)
    u = np.zeros(5)
    u[ROTATION], u[PRONATION] = 1.0, -1.0
    u /= np.linalg.norm(u)
    assert np.allclose(cuff.processing.jacobian(q) @ u, 0.0, atol=1e-12)
    assert np.allclose(cuff.source.cuff_wrench(q, u), 0.0, atol=1e-9)
    assert np.allclose(cuff.torque(q, q, tau), tau - (u @ tau) * u, atol=1e-9)


def test_the_readings_noise_and_bias_are_deterministic_for_a_seed() -> None:
    q, tau = np.radians([20.0, 30.0, 0.0, 45.0, 10.0]), np.array([1.0, -2.0, 0.5, 3.0, 0.2])
    bias = np.array([2.0, -1.0, 5.0, 0.3, 0.0, -0.2])

    def readings(seed: int) -> np.ndarray:
        spec = SimSensorSpec(noise_force=0.5, noise_moment=0.05, bias=bias, seed=seed)
        source = SimulatedCuffSensor(ROBOT.model, spec)
        return np.array([source.read(q, tau) for _ in range(2000)])

    a = readings(3)
    assert np.array_equal(a, readings(3)) and not np.array_equal(a, readings(4))
    wrench = SimulatedCuffSensor(ROBOT.model, SimSensorSpec()).cuff_wrench(q, tau)
    error = a - wrench
    assert np.allclose(error.mean(axis=0), bias, atol=4 * 0.5 / np.sqrt(2000))
    assert np.allclose(error.std(axis=0), [0.5] * 3 + [0.05] * 3, rtol=0.1)


@pytest.mark.parametrize("cutoff_hz", [20.0, 100.0, None])
def test_the_noises_rise_over_one_cycle_follows_the_filter(cutoff_hz: float | None) -> None:
    """White noise of σ_τ on a joint's torque rises over one cycle by σ = (1 − a)·σ_τ·√(2/(1 + a)) after the
    low-pass (σ_τ: the unfiltered channel's): what the spasticity catch's one-cycle rate sees."""
    q, still = np.radians([10.0, 10.0, 0.0, 55.0, 0.0]), np.zeros(5)

    def channel(cutoff: float | None) -> np.ndarray:
        cuff = SimFtCuff(ROBOT.model, SimSensorSpec(cutoff_hz=cutoff, noise_force=0.2, noise_moment=0.01), 1e-3)
        cuff.tare(q, still)
        return np.array([cuff.torque(q, q, still).copy() for _ in range(20_000)])[500:]

    sigma = channel(None).std(axis=0)
    a = lowpass_pole(cutoff_hz, 1e-3)
    rise = np.diff(channel(cutoff_hz), axis=0).std(axis=0)
    assert np.allclose(rise, (1.0 - a) * sigma * np.sqrt(2.0 / (1.0 + a)), rtol=0.03)


def request(deploy: dict[str, Any]) -> DriverRequest:
    return DriverRequest(Section(deploy, "sim.yaml"), ROBOT, "exo5.yaml", 1000.0, False, "lockstep", True, False)


@pytest.mark.parametrize(("deploy", "message"), [
    ({"interaction_sensor": "strain_gauge"}, "interaction_sensor: 'strain_gauge' is not one of none, ideal, ft_cuff"),
    ({"interaction_sensor": True}, "interaction_sensor: expected a string, got bool True"),
    ({"ft_sensor": {}}, "ft_sensor: configures an F/T cuff sensor, but interaction_sensor is 'none': "
                        "set interaction_sensor: ft_cuff or remove ft_sensor"),
    ({"interaction_sensor": "ft_cuff", "ft_sensor": {"frame": "wrist"}},
     "ft_sensor.frame: 'wrist' is not a frame of the robot model"),
    ({"interaction_sensor": "ft_cuff", "ft_sensor": {"cutoff_hz": 500}},
     "ft_sensor.cutoff_hz: 500 Hz must be in (0, 500) Hz, below the control rate's Nyquist frequency "
     "(null: unfiltered)"),
    ({"interaction_sensor": "ft_cuff", "ft_sensor": {"bias": [1, 2, 3]}}, "ft_sensor.bias: expected 6 numbers, got 3"),
    ({"interaction_sensor": "ft_cuff", "ft_sensor": {"bias": [0, 0, 0, 0, 200, 0]}},
     "ft_sensor.bias[4]: value 200 is outside [-100, 100]"),
    ({"interaction_sensor": "ft_cuff", "ft_sensor": {"noise_force": -1}},
     "ft_sensor.noise_force: value -1.0 is outside [0.0, 100.0]"),
    ({"interaction_sensor": "ft_cuff", "ft_sensor": {"xzy": [0, 0, 0]}},
     "ft_sensor.xzy: unknown key (did you mean 'xyz'?)"),
    ({"interaction_sensor": "ft_cuff", "ft_sensor": {"tare_samples": 0}},
     "ft_sensor.tare_samples: value 0 is outside [1, 100000]"),
])
def test_a_bad_sensor_config_is_refused_on_one_line_naming_file_and_key(deploy: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        plan_sim(request(deploy))
    assert str(err.value) == f"sim.yaml: {message}"


def test_the_ft_sensor_section_sets_the_mount_filter_and_errors() -> None:
    plan = plan_sim(request({"interaction_sensor": "ft_cuff", "ft_sensor": {
        "frame": "forearm", "xyz": [0, 0.04, -0.15], "rpy": [0, 0, 1.57], "cutoff_hz": 40, "noise_force": 0.2,
        "seed": 7}}))
    spec = plan.ft_sensor
    assert spec is not None and not plan.interaction_sensor
    assert spec.mount.frame == "forearm" and np.array_equal(spec.mount.xyz, [0, 0.04, -0.15])
    assert (spec.cutoff_hz, spec.noise_force, spec.noise_moment, spec.seed, spec.tare_samples) == (40, 0.2, 0, 7, 100)
    assert plan_sim(request({"interaction_sensor": "ideal"})).interaction_sensor
    assert CuffMount().frame == "wrist_cuff"
