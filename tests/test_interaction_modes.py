"""Interaction modes as admittances around the inner law: the virtual arm's closed forms (terminal
velocity, elastic equilibrium, weight-support balance), soft walls that bound the penetration by
τ/K_w, and assist-as-needed's gain recurrence, its completion with no effort from the patient, and its
path error: free ahead along the path, time-indexed behind it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from exort.interaction.modes import (
    AssistAsNeeded,
    InteractionMode,
    VirtualArm,
    resistive,
    transparent,
    weight_support,
)
from exort.trajectory.reference import Reference

N = 2
H = 1e-3
WIDE = np.array([[-10.0, 10.0]] * N)


def arm(rom: np.ndarray = WIDE, **changes: float) -> VirtualArm:
    return VirtualArm(inertia=np.array([0.05, 0.02]), damping=np.array([2.0, 0.5]), range_of_motion=rom, **changes)


def run(mode: InteractionMode, tau: np.ndarray, steps: int, start: np.ndarray | None = None) -> list[Reference]:
    q0 = np.zeros(N) if start is None else start
    ref = Reference.hold(q0)
    mode.reset(q0, ref)
    return [mode.shape(ref, tau, H) for _ in range(steps)]


def test_passive_tracks_the_session_reference_itself() -> None:
    ref = Reference.hold(np.ones(N))
    assert InteractionMode().shape(ref, np.full(N, 5.0), H) is ref


def test_transparent_reaches_the_terminal_velocity_of_its_damping_in_closed_form() -> None:
    tau = np.array([1.0, -0.3])
    a = arm()
    out = run(transparent(a), tau, 500)
    k = np.arange(1, 501)[:, None]
    expected = tau / a.damping * (1.0 - (1.0 - H * a.damping / a.inertia) ** k)  # semi-implicit Euler, exactly
    assert np.allclose([r.dq for r in out], expected, rtol=1e-9, atol=1e-12)


def test_resistive_settles_where_the_spring_balances_the_patient() -> None:
    tau, stiffness, rest = np.array([2.0, -1.0]), np.array([40.0, 10.0]), np.array([0.1, 0.2])
    out = run(resistive(arm(), stiffness, np.array([1.0, 0.2]), rest), tau, 5000)
    assert np.allclose(out[-1].q, rest + tau / stiffness, atol=1e-6)


def test_weight_support_balances_the_unsupported_share_of_the_weight() -> None:
    def gravity(q: np.ndarray) -> np.ndarray:
        return np.array([3.0, 1.0]) * np.cos(q)

    q0 = np.array([0.4, -0.2])
    for fraction in (0.0, 0.3, 1.0):
        mode = weight_support(arm(), gravity, fraction)
        held = (1.0 - fraction) * gravity(q0)
        assert np.allclose(mode.sample(q0, np.zeros(N), Reference.hold(q0), held)[2], 0.0)
    assert np.array_equal(weight_support(arm(), gravity, 1.0).sample(q0, q0, Reference.hold(q0), q0)[4], np.zeros(N))
    with pytest.raises(ValueError, match="fraction"):
        weight_support(arm(), gravity, 1.2)


@settings(max_examples=12, deadline=None)
@given(push=st.floats(0.5, 20.0), stiffness=st.floats(100.0, 1000.0))
def test_a_soft_wall_holds_a_steady_push_at_its_spring_penetration(push: float, stiffness: float) -> None:
    """Static: the wall's spring balances the push at p = τ/K_w. Peak: the arm enters at most at its terminal
    velocity v = τ/D_v, so energy gives ½K_w p² ≤ ½M_v v² + τp, i.e. p ≤ (τ + √(τ² + K_w M_v v²))/K_w."""
    rom = np.array([[-0.5, 0.5]] * N)
    a = arm(rom, wall_stiffness=stiffness, wall_damping=5.0)
    edge = 0.5 - a.wall_margin
    out = run(transparent(a), np.full(N, push), 2500, start=np.full(N, edge - 0.05))
    penetration = np.array([r.q - edge for r in out])
    assert np.allclose(penetration[-1], push / stiffness, rtol=0.02, atol=1e-4)
    v = push / a.damping
    bound = (push + np.sqrt(push**2 + stiffness * a.inertia * v**2)) / stiffness
    assert np.all(penetration.max(axis=0) <= bound + 1e-9)


def _assist(virtual: VirtualArm | None = None, **changes: float) -> AssistAsNeeded:
    params = dict(tunnel=np.full(N, 0.05), gain=np.full(N, 20.0), path_damping=np.full(N, 1.0), forgetting=0.8,
                  learning=50.0, gain_max=np.full(N, 200.0))
    params.update(changes)
    return AssistAsNeeded(virtual or arm(), **params)  # type: ignore[arg-type]


def test_the_assistance_gain_follows_its_forgetting_recurrence_and_stays_bounded() -> None:
    heavy = VirtualArm(inertia=np.full(N, 1e12), damping=np.zeros(N), range_of_motion=WIDE)  # it stays at 0
    mode = _assist(heavy)
    mode.reset(np.zeros(N), Reference.hold(np.zeros(N)))
    for i in range(5):  # no error: the gain decays geometrically
        mode.end_repetition(i)
    assert np.allclose(mode.gain, 20.0 * 0.8**5)
    far = Reference.hold(np.full(N, 1.0))  # a constant excess error of 0.95 rad each cycle
    for i in range(40):
        mode.shape(far, np.zeros(N), H)
        mode.end_repetition(5 + i)
    assert np.allclose(mode.gain, 200.0)  # the fixed point 50·0.95/0.2 = 237.5 is above the bound
    assert len(mode.gains) == 46


def test_with_no_effort_the_assistance_completes_the_movement_within_its_tunnel() -> None:
    mode = _assist()
    mode.reset(np.zeros(N), Reference.hold(np.zeros(N)))
    target = np.array([0.8, -0.6])
    for k in range(6000):
        s = min(k * H / 2.0, 1.0)
        q_d = target * (10 * s**3 - 15 * s**4 + 6 * s**5)
        out = mode.shape(Reference(q_d, np.zeros(N), np.zeros(N), np.zeros(N)), np.zeros(N), H)
    assert np.all(np.abs(out.q - target) <= 0.05 + 1e-3)


GOAL = np.array([0.8, -0.6])


def _min_jerk(t: float, duration: float) -> float:
    s = min(max(t / duration, 0.0), 1.0)
    return float(10 * s**3 - 15 * s**4 + 6 * s**5)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(-0.3, 0.3))
def test_the_path_error_is_free_ahead_along_the_path_and_time_indexed_behind(progress: float, other: float,
                                                                             across: float) -> None:
    """With no tunnel, the torque of a gain k = 20 alone is −k·e, that of a path damping B_a = 1 alone −ė."""
    assume(abs(other - progress) > 1e-9)  # at q_d itself the velocity error switches between the two
    spring, damper = _assist(tunnel=np.zeros(N), path_damping=np.zeros(N)), _assist(gain=np.zeros(N))
    normal = np.array([0.6, 0.8])  # unit, across the path
    ref = Reference(progress * GOAL, 0.4 * GOAL, np.zeros(N), np.zeros(N))
    q = other * GOAL + across * normal
    for mode in (spring, damper):
        mode.begin_segment(np.zeros(N), GOAL)
    error = -spring.sample(q, GOAL, ref, np.zeros(N))[4] / 20.0
    rate = -damper.sample(q, GOAL, ref, np.zeros(N))[4]
    if other > progress:  # ahead along the path: only the offset across it, and no braking along it
        assert np.allclose(error, across * normal, atol=1e-12)
        assert np.allclose(rate, 0.0, atol=1e-12)
    else:
        assert np.allclose(error, q - ref.q, atol=1e-12)
        assert np.allclose(rate, 0.6 * GOAL, atol=1e-12)


@pytest.mark.parametrize(("patient_time", "grows"), [(1.0, False), (2.0, False), (4.0, True)])
def test_a_patient_ahead_of_the_path_draws_no_gain_and_one_behind_it_does(patient_time: float, grows: bool) -> None:
    """The patient (a stiff spring to its own minimum-jerk move over ``patient_time``) on a 2 s path."""
    mode = _assist(gain=np.full(N, 5.0))
    mode.reset(np.zeros(N), Reference.hold(np.zeros(N)))
    mode.begin_segment(np.zeros(N), GOAL)
    out = Reference.hold(np.zeros(N))
    for k in range(3000):
        t = k * H
        q_d = GOAL * _min_jerk(t, 2.0)
        intention = GOAL * _min_jerk(t, patient_time)
        tau = 400.0 * (intention - out.q) - 20.0 * out.dq
        out = mode.shape(Reference(q_d, np.zeros(N), np.zeros(N), np.zeros(N)), tau, H)
    mode.end_repetition(0)
    if grows:
        assert np.all(mode.gain > 5.0)
    else:
        assert np.allclose(mode.gain, 5.0 * 0.8)  # no excess error: the gain only forgets
