"""The simulated patient: minimum-jerk intention after a reaction delay, Lance's spasticity, tremor at its
frequency, fatigue over repetitions, determinism for a seed, and its torque acting on the sim plant."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.sim_backend.build import make_plant
from drivers.sim_backend.driver import SimJointInterface
from drivers.sim_backend.patient import PatientModel, SimulatedPatient, quintic_coefficients, quintic_state
from exort.model import load_robot
from hal.config_section import Section
from hal.errors import ConfigError
from hal.types import JointCommand

N = 5


def _model(**changes) -> PatientModel:
    base = PatientModel.from_section(Section({}, "p.yaml"), N)
    return dataclasses.replace(base, **changes)


finite = st.floats(-3.0, 3.0)


@settings(max_examples=60, deadline=None)
@given(p0=finite, v0=finite, a0=finite, goal=finite, duration=st.floats(0.2, 5.0))
def test_the_quintic_meets_its_boundary_conditions(p0, v0, a0, goal, duration):
    c = quintic_coefficients(np.array([p0]), np.array([v0]), np.array([a0]), np.array([goal]), duration)
    start, end = quintic_state(c, 0.0), quintic_state(c, duration)
    assert np.allclose([x[0] for x in start], [p0, v0, a0], atol=1e-9)
    assert np.allclose([x[0] for x in end], [goal, 0.0, 0.0], atol=1e-6 * (1 + abs(goal - p0) + abs(v0) + abs(a0)))


def test_a_movement_from_rest_has_the_minimum_jerk_peak_velocity_at_mid_time():
    c = quintic_coefficients(np.zeros(1), np.zeros(1), np.zeros(1), np.ones(1), 2.0)
    _, v_mid, a_mid = quintic_state(c, 1.0)
    assert v_mid[0] == pytest.approx(1.875 / 2.0)  # 15/8 · Δ/T
    assert a_mid[0] == pytest.approx(0.0, abs=1e-12)


def test_the_patient_starts_moving_only_after_the_reaction_delay():
    patient = SimulatedPatient(_model(reaction_delay_s=0.25, movement_time_s=1.0), N)
    patient.reset(0.0, np.zeros(N))
    patient.cue(1.0, np.ones(N), 0)
    assert np.array_equal(patient.intention(1.2)[0], np.zeros(N))
    assert np.all(patient.intention(1.3)[0] > 0.0)
    assert np.allclose(patient.intention(2.25)[0], np.ones(N))


def test_a_patient_with_no_strength_and_no_symptoms_gives_no_torque():
    patient = SimulatedPatient(_model(strength=np.zeros(N)), N)
    patient.cue(0.0, np.ones(N), 0)
    assert np.array_equal(patient.torque(1.0, np.zeros(N), np.full(N, 0.5)), np.zeros(N))


def test_spasticity_is_zero_below_the_catch_velocity_and_opposes_motion_above_it():
    patient = SimulatedPatient(_model(spasticity_gain=np.full(N, 2.0), catch_velocity=np.full(N, 1.0)), N)
    dq = np.array([0.5, 1.5, -1.5, -0.9, 3.0])
    torque = patient.torque(0.0, np.zeros(N), dq)
    assert np.allclose(torque, [0.0, -1.0, 1.0, 0.0, -4.0])


def test_tremor_is_a_sinusoid_at_its_frequency_and_its_phase_is_fixed_by_the_seed():
    model = _model(tremor_amplitude=np.full(N, 0.5), tremor_hz=6.0, seed=3)
    t = np.arange(0.0, 2.0, 1e-3)
    trace = np.array([SimulatedPatient(model, N).torque(s, np.zeros(N), np.zeros(N)) for s in t])
    spectrum = np.abs(np.fft.rfft(trace[:, 0]))
    assert np.fft.rfftfreq(len(t), 1e-3)[np.argmax(spectrum)] == pytest.approx(6.0, abs=0.5)
    assert np.max(np.abs(trace)) == pytest.approx(0.5, rel=1e-3)
    again = SimulatedPatient(model, N).torque(0.123, np.zeros(N), np.zeros(N))
    other = SimulatedPatient(dataclasses.replace(model, seed=4), N).torque(0.123, np.zeros(N), np.zeros(N))
    assert np.array_equal(again, trace[123]) and not np.allclose(again, other)


@given(reps=st.integers(0, 60), rate=st.floats(0.0, 0.5), floor=st.floats(0.0, 1.0))
def test_fatigue_decays_strength_geometrically_down_to_its_floor(reps, rate, floor):
    patient = SimulatedPatient(_model(strength=np.full(N, 0.8), fatigue_per_repetition=rate, fatigue_floor=floor,
                                      reaction_delay_s=0.0), N)
    patient.cue(0.0, np.zeros(N), reps)
    patient.intention(0.0)
    assert np.allclose(patient.strength(), 0.8 * max(floor, (1 - rate) ** reps))


def test_an_out_of_range_value_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match=r"strength.*1\.5"):
        PatientModel.from_section(Section({"strength": 1.5}, "p.yaml"), N)
    with pytest.raises(ConfigError, match="tremor_hz"):
        PatientModel.from_section(Section({"tremor_hz": 12}, "p.yaml"), N)


def test_a_strong_patient_moves_a_gravity_compensated_arm_to_the_goal():
    robot = load_robot()
    patient = SimulatedPatient(_model(strength=np.ones(N), stiffness=np.full(N, 40.0), damping=np.full(N, 3.0),
                                      reaction_delay_s=0.1, movement_time_s=1.0), N)
    q0 = np.array([0.2, 0.2, 0.0, 0.5, 0.0])
    goal = q0 + np.array([0.3, 0.2, 0.2, 0.4, 0.3])
    sim = SimJointInterface(make_plant(robot), robot.joint_names, period_s=1e-3, q0=q0, patient=patient)
    sim.configure()
    sim.activate()
    patient.cue(0.0, goal, 0)
    for _ in range(4000):
        state = sim.read()
        sim.write(JointCommand(robot.gravity(state.q)))
    assert np.allclose(sim.read().q, goal, atol=0.01)
    assert np.allclose(sim.patient_torque, 0.0, atol=0.5)
