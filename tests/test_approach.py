"""The shaped approach of the dynamic law (``exort.controllers.approach``): the offset move's start, end and limits,
the coupled limits' torque bound, σ ≈ 0 at the first update, the unshaped law bit for bit when the run starts on
its reference, and the bandwidth-designed rows' tracking after the approach on scenario 1."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exort.controllers import make_controller
from exort.controllers.approach import ShapedApproach, coupled_limits, offset_move
from exort.controllers.sliding_mode import SlidingMode
from exort.model import RobotModel
from exort.research.rows import PAPER_DIR, design_rows
from exort.research.scenario import load_scenario
from exort.research.simulate import simulate
from exort.trajectory.reference import Reference
from hal.errors import ConfigError
from hal.types import FloatArray, JointState

DYNAMIC = ["dsmc", "dsmc_exp", "dtsmc_exp", "adtsmc_exp"]
UNSHAPED = {"approach": "none"}
#: per dynamic row at 10 Hz on scenario 1: the controller, t [s] and e [rad]
BandwidthRuns = dict[str, tuple[SlidingMode, FloatArray, FloatArray]]

offsets = st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3).map(np.array)
limits = st.lists(st.floats(1.0, 1e4), min_size=3, max_size=3).map(np.array)
jerks = st.lists(st.floats(10.0, 1e6), min_size=3, max_size=3).map(np.array)


@settings(max_examples=80, deadline=None)
@given(e0=offsets, de0=offsets, acc=limits, jerk=jerks)
def test_the_offset_starts_at_the_error_and_rests_at_zero_within_its_limits(
        e0: FloatArray, de0: FloatArray, acc: FloatArray, jerk: FloatArray) -> None:
    """For every joint Ruckig plans (it refuses only offsets at its precision, |e₀| < 10⁻⁶ rad and
    |ė₀| < 10⁻² rad/s here), which then stay at rest."""
    refused: list[str] = []
    move = offset_move(e0, de0, acc, jerk, refused)
    planned = np.array([not any(r.startswith(f"joint {j}:") for r in refused) for j in range(3)])
    assert np.all((np.abs(e0) < 1e-6) & (np.abs(de0) < 1e-2) | planned)
    assert np.all(move.table[~planned] == 0.0) and np.all(move.duration[~planned] == 0.0)
    e0, de0 = np.where(planned, e0, 0.0), np.where(planned, de0, 0.0)
    start = move.sample(np.array([0.0]))[0]
    assert start[0] == pytest.approx(e0, abs=1e-9) and start[1] == pytest.approx(de0, abs=1e-9)
    assert np.all(start[2] == 0.0)
    end = move.sample(move.duration * (1 - 1e-12))  # row i: every joint just before joint i's end
    scale = np.abs(e0) + np.abs(de0) + 1.0
    for j in range(3):
        assert abs(end[j, 0, j]) <= 1e-7 * scale[j] and abs(end[j, 1, j]) <= 1e-6 * scale[j] * acc[j]
    assert np.all(move.sample(move.duration)[np.arange(3), :, np.arange(3)] == 0.0)  # exactly 0 from the end on
    bounds = np.concatenate([move.table[:, :, 0].ravel(), move.duration])
    times = np.sort(np.concatenate([np.linspace(0.0, move.duration.max(), 2001), bounds, bounds * (1 - 1e-12)]))
    path = move.sample(times)
    assert np.all(np.abs(path[:, 2]) <= acc * (1 + 1e-9) + 1e-9)
    assert np.all(np.abs(path[:, 3]) <= jerk * (1 + 1e-12))


def test_an_offset_at_ruckigs_precision_is_refused_or_raises() -> None:
    """Ruckig finds no profile for e₀ = ė₀ = 1.7·10⁻⁸ at a jerk limit of 37651 (hypothesis found it): without a
    ``refused`` list the call raises, naming the joint."""
    args = np.array([1.7e-8, 0.5]), np.array([1.7e-8, 0.0]), np.array([3.0, 3.0]), np.array([37651.0, 37651.0])
    with pytest.raises(ValueError, match="joint 0"):
        offset_move(*args)
    refused: list[str] = []
    move = offset_move(*args, refused)
    assert len(refused) == 1 and move.duration[0] == 0.0 < move.duration[1]


@pytest.mark.parametrize("distance", [0.01, 1.0, 4.9])
def test_a_jerk_limited_rest_to_rest_move_takes_its_closed_form_time(distance: float) -> None:
    """Acceleration limit out of reach: jerk +J, −J, −J, +J for τ each, D = 2Jτ³, so T = 4(D/2J)^⅓."""
    jerk = 500.0
    move = offset_move(np.array([distance]), np.zeros(1), np.array([1e9]), np.array([jerk]))
    assert move.duration[0] == pytest.approx(4 * (distance / (2 * jerk)) ** (1 / 3), rel=1e-9)


spd = st.lists(st.floats(-1.0, 1.0), min_size=25, max_size=25).map(
    lambda v: (a := np.array(v).reshape(5, 5)) @ a.T + 0.01 * np.eye(5))


@settings(max_examples=60, deadline=None)
@given(mass=spd, bound=st.lists(st.floats(1.0, 100.0), min_size=5, max_size=5).map(np.array),
       moving=st.lists(st.booleans(), min_size=5, max_size=5).map(np.array))
def test_coupled_limits_keep_every_joints_torque_within_its_bound(mass: FloatArray, bound: FloatArray,
                                                                  moving: FloatArray) -> None:
    """Whatever the signs of the moving joints' accelerations at their limits, every joint's torque M x stays
    within its bound; fewer moving joints leave each of them at least as much."""
    x, x_all = coupled_limits(mass, bound, moving), coupled_limits(mass, bound)
    assert np.all(x > 0.0) and np.all(x <= bound / np.diag(mass) * (1 + 1e-12))
    assert np.all(x >= x_all * (1 - 1e-12))
    for signs in itertools.product((-1.0, 1.0), repeat=5):
        assert np.all(np.abs(mass @ (np.array(signs) * x * moving)) <= bound * (1 + 1e-9))
    assert coupled_limits(np.diag(np.diag(mass)), bound) == pytest.approx(bound / np.diag(mass))


def _state(q: FloatArray, dq: FloatArray, stamp: int = 0) -> JointState:
    s = JointState.zeros(q.size)
    s.q, s.dq, s.stamp_ns = q.copy(), dq.copy(), stamp
    return s


#: errors [rad or rad/s], 0 or 1e-12 to 3 in size: the shaping rule's relative rounding margin (LAYER_ROUNDING)
#: fails where the law's σ/φ underflows to a subnormal (at ė₀ = 5e-324, reach(σ₀) is 0 against λσ₀ = 1e-320)
error = st.one_of(st.just(0.0), st.floats(1e-12, 3.0), st.floats(-3.0, -1e-12))
errors = st.lists(error, min_size=5, max_size=5).map(np.array)


@settings(max_examples=25, deadline=None)
@given(e0=errors, de0=errors)
def test_sigma_starts_near_zero_on_every_shaped_joint(robot: RobotModel, e0: FloatArray, de0: FloatArray) -> None:
    """At the first update σ_j ≈ 0 on the joints the approach moves, which are those on which the unshaped σ would
    fall slower than at the pole λ, min(|reach(σ₀)|, ρ_j) < λ|σ₀|; elsewhere σ is the unshaped law's,
    α₂(ė₀ + α₁e₀) (γ = 1, u started at the static equivalent torque, so ṡ₀ = 0)."""
    ref = Reference(np.full(5, 0.3), np.zeros(5), np.zeros(5), np.zeros(5))
    state = _state(ref.q + e0, de0)
    shaped, plain = make_controller("dsmc", robot), make_controller("dsmc", robot, UNSHAPED)
    assert isinstance(shaped, SlidingMode) and shaped.approach is not None
    for ctl in (shaped, plain):
        ctl.reset(state, ref)
        ctl.update(0.0, state, ref, 1e-3)
    sigma, sigma_plain = shaped.diagnostics()["sigma"], plain.diagnostics()["sigma"]
    a1, a2 = shaped.alpha1, shaped.alpha2
    assert sigma_plain == pytest.approx(a2 * (de0 + a1 * e0), rel=1e-9, abs=1e-9)
    inertia = np.diag(robot.mass_matrix(state.q))
    speed = np.minimum(np.abs(shaped.reach(sigma_plain, shaped.k1, shaped.k2)), shaped.reach_budget / inertia)
    moved = shaped.approach.move.duration > 0.0
    assert np.array_equal(moved, speed < (1 - 1e-9) * shaped.reach_pole * np.abs(sigma_plain))
    assert np.all(np.abs(sigma[moved]) <= 1e-9 * (1.0 + np.abs(sigma_plain[moved])))
    assert np.array_equal(sigma[~moved], sigma_plain[~moved])


def test_sigma_starts_at_zero_on_scenario_1_where_the_unshaped_law_starts_at_alpha2_s0(robot: RobotModel) -> None:
    """Scenario 1 starts 0.59-0.95 rad off: σ at the first update is 0 up to rounding on the shaped joints (the
    shoulders and the elbow, far outside their boundary layers), against α₂|s₀|^γ sign s₀ (≈ α₁α₂e₀ + α₂ė₀ at
    γ = 1) for the unshaped law; the forearm's σ₀ lies in its layer (φ ≈ 1.2·10³ rad/s²) and is not shaped."""
    sc = load_scenario("paper_s1")
    ref = sc.reference.sample(0.0)
    state = _state(sc.q0, sc.dq0)
    sigma = {}
    for label, overrides in (("shaped", None), ("plain", UNSHAPED)):
        ctl = make_controller("dsmc", robot, overrides)
        assert isinstance(ctl, SlidingMode)
        ctl.reset(state, ref)
        ctl.update(0.0, state, ref, 1e-3)
        sigma[label] = ctl.diagnostics()["sigma"].copy()
        if ctl.approach is not None:
            moved = ctl.approach.move.duration > 0.0
    e0, de0 = sc.q0 - ref.q, sc.dq0 - ref.dq
    assert sigma["plain"] == pytest.approx(ctl.alpha2 * (de0 + ctl.alpha1 * e0), rel=1e-9)
    assert moved.tolist() == [True, True, True, True, False]
    assert np.all(np.abs(sigma["shaped"][moved]) <= 1e-9 * np.abs(sigma["plain"][moved]))
    assert sigma["shaped"][4] == sigma["plain"][4]


def test_a_run_that_starts_on_its_reference_is_the_unshaped_law_bit_for_bit(robot: RobotModel) -> None:
    sc = load_scenario("paper_s1")
    ref = sc.reference.sample(0.0)
    sc = sc.replace(q0=ref.q, dq0=ref.dq, duration=1.0)
    shaped = make_controller("adtsmc_exp", robot)
    a = simulate(sc, shaped, robot)
    b = simulate(sc, make_controller("adtsmc_exp", robot, UNSHAPED), robot)
    assert isinstance(shaped, SlidingMode) and shaped.approach is not None and not shaped.approach.running
    assert a.tau.tobytes() == b.tau.tobytes()


def test_the_shaped_reference_is_the_given_one_once_the_offset_is_zero(robot: RobotModel) -> None:
    approach = ShapedApproach(robot.torque_peak, robot.torque_rate_limit, 0.4, 0.75)
    approach.start(np.full(5, 0.2), np.zeros(5), robot.mass_matrix(np.zeros(5)))
    ref = Reference(np.ones(5), np.zeros(5), np.zeros(5), np.zeros(5))
    assert approach.shift(ref, 1e-3).q == pytest.approx(ref.q + 0.2)
    while approach.t < approach.move.duration.max():
        assert approach.shift(ref, 1e-3) is not ref
    assert approach.shift(ref, 1e-3) is ref


@pytest.mark.parametrize("e0", [np.inf, np.nan, 1e12])
def test_a_joint_ruckig_refuses_is_not_shaped(robot: RobotModel, e0: float) -> None:
    approach = ShapedApproach(robot.torque_peak, robot.torque_rate_limit, 0.4, 0.75)
    approach.start(np.array([e0, 0.2, 0.0, 0.0, 0.0]), np.zeros(5), robot.mass_matrix(np.zeros(5)))
    ref = Reference(np.ones(5), np.zeros(5), np.zeros(5), np.zeros(5))
    assert approach.error.startswith("joint 0: no approach move")
    assert approach.running and approach.move.duration[0] == 0.0 < approach.move.duration[1]
    shaped = approach.shift(ref, 1e-3)
    assert shaped.q[0] == ref.q[0] and shaped.q[1] == pytest.approx(ref.q[1] + 0.2)


def test_the_unbounded_law_takes_no_approach(robot: RobotModel) -> None:
    with pytest.raises(ConfigError, match="approach"):
        make_controller(PAPER_DIR / "dsmc.yaml", robot, {"approach": "shaped"})
    with pytest.raises(ConfigError, match="approach_torque_share"):
        make_controller("dsmc", robot, {"approach_torque_share": 1.5})


@pytest.fixture(scope="module")
def bandwidth_runs(robot: RobotModel) -> BandwidthRuns:
    sc = load_scenario("paper_s1").replace(duration=3.0)
    runs = {}
    for name, row in zip(DYNAMIC, design_rows(sc, DYNAMIC, robot, bandwidth_hz=10.0), strict=True):
        ctl = make_controller(row.config, robot, row.overrides)
        assert isinstance(ctl, SlidingMode)
        r = simulate(sc, ctl, robot)
        runs[name] = ctl, r.t, r.e
    return runs


@pytest.mark.parametrize("name", DYNAMIC)
def test_raising_alpha_does_not_break_the_loop(name: str, bandwidth_runs: BandwidthRuns) -> None:
    """At 10 Hz (α₁ = 2α₂ = 231 /s at γ = 1, 126 /s at γ = 1.3), once the approach is over and five of the
    surface's slowest time constants 1/α₂ have passed, the error is within 1 % of the largest initial error (the
    unshaped law was still 0.7 rad off after 5 s: ``failed``)."""
    ctl, t, e = bandwidth_runs[name]
    assert ctl.approach is not None
    settled = t >= ctl.approach.move.duration.max() + 5.0 / ctl.alpha2.min()
    assert math.isclose(ctl.alpha1.min(), 2 * ctl.alpha2.min()) and ctl.alpha2.min() > 50.0
    assert np.abs(e[settled]).max() <= 0.01 * np.abs(e[0]).max()
