"""The sliding-mode family (smc, dsmc, dsmc_exp, dtsmc_exp, adtsmc_exp): derivatives, the law, finite-time
reaching, smoothness, reset and configuration errors; convergence and extremes for all six paper rows."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
import yaml

from drivers.sim_backend.build import make_plant
from drivers.sim_backend.driver import SimJointInterface
from exort.config import read_yaml
from exort.controllers import controller_config_path, make_controller
from exort.controllers.sliding_mode import SlidingMode
from exort.model import RobotModel
from exort.research.metrics import tracking_indices
from exort.research.scenario import load_scenario
from exort.research.simulate import SimResult, simulate
from exort.trajectory.reference import Reference
from hal.errors import ConfigError
from hal.types import JointCommand, JointState

FAMILY = ("smc", "dsmc", "dsmc_exp", "dtsmc_exp", "adtsmc_exp")
DYNAMIC = ("dsmc", "dsmc_exp", "dtsmc_exp", "adtsmc_exp")
ROWS = (*FAMILY, "asmc_fnn")  # the paper's six rows


def _state(q: np.ndarray, dq: np.ndarray) -> JointState:
    s = JointState.zeros(q.size)
    s.q, s.dq = q.copy(), dq.copy()
    return s


def test_analytic_jerk_terms_match_finite_differences(robot: RobotModel) -> None:
    """Ḟ + Ġu = ∂q̈/∂q·q̇ + ∂q̈/∂q̇·q̈ (computeABADerivatives) equals d/dt q̈(q, q̇, u) at fixed u."""
    rng = np.random.default_rng(3)
    model, data = robot.model, robot.model.createData()
    for _ in range(5):
        q, dq, ddq = rng.uniform(-1, 1, (3, robot.n))
        tau = rng.uniform(-5, 5, robot.n)
        pin.computeABADerivatives(model, data, q, dq, tau)
        analytic = data.ddq_dq @ dq + data.ddq_dv @ ddq
        h = 1e-6
        ahead = pin.aba(model, data, q + h * dq, dq + h * ddq, tau)
        behind = pin.aba(model, data, q - h * dq, dq - h * ddq, tau)
        fd = (ahead - behind) / (2 * h)
        assert np.allclose(analytic, fd, rtol=1e-5, atol=1e-6)


def test_dynamic_law_makes_the_true_jerk_follow_the_reaching_law(robot: RobotModel) -> None:
    """With ẇ from the law, the nominal plant's q⃛ (finite differences of ABA along q̇, q̈ and the command
    u = w + f(q̇), the friction compensated at each velocity) equals q⃛_d − α₁ë − α₂γ|s|^{γ−1}ṡ − reach(σ):
    so σ̇ = −reach(σ). This fails if G had the wrong sign, or if Ḟ + Ġu were wrong. (In the first step after
    the reset q̇ has not moved, so the command's rate is ẇ alone. Without the shaped approach, so that the
    reference the law tracks is q_d itself.)"""
    ctl = make_controller("dtsmc_exp", robot, {"approach": "none"})
    assert isinstance(ctl, SlidingMode)
    ref = Reference(np.full(5, 0.3), np.full(5, 0.2), np.full(5, -0.1), np.full(5, 0.05))
    q = ref.q + np.array([0.02, -0.01, 0.015, -0.02, 0.01])
    dq = ref.dq + np.array([-0.01, 0.02, 0.01, 0.03, -0.02])
    state = _state(q, dq)
    ctl.reset(state, ref)
    u0 = ctl.u.copy()
    ctl.update(0.0, state, ref, 1e-3)
    d = ctl.diagnostics()
    acc = ctl.accel.value
    u_dot = d["u_dot"]
    assert np.all(np.abs(u_dot) < ctl.rate_limit)  # not clipped, so the law is exact here

    def qdd(sign: float, h: float) -> np.ndarray:
        qq, vv = q + sign * h * dq, dq + sign * h * acc
        uu = u0 - robot.friction(dq) + sign * h * u_dot + robot.friction(vv)  # w + f(q̇) along the path
        return pin.aba(robot.model, robot.model.createData(), qq, vv, uu - robot.friction(vv))

    h = 1e-6
    jerk = (qdd(1, h) - qdd(-1, h)) / (2 * h)
    s, sigma = d["s"], d["sigma"]
    de = dq - ref.dq
    dde = acc - ref.ddq
    ds = dde + ctl.alpha1 * de
    target = (ref.dddq - ctl.alpha1 * dde - ctl.alpha2 * ctl.gamma * np.abs(s) ** (ctl.gamma - 1) * ds
              - ctl.reach(sigma, ctl.k1, ctl.k2))
    assert np.allclose(jerk, target, rtol=1e-4, atol=1e-3)


def test_reaching_term_is_odd_bounded_and_zero_at_zero(robot: RobotModel) -> None:
    """The printed term (the paper protocol's ``bounded: false``)."""
    ctl = make_controller("configs/controllers/paper/dtsmc_exp.yaml", robot)
    assert isinstance(ctl, SlidingMode) and ctl.k3 is not None
    x = np.array([-1e6, -3.0, 0.0, 3.0, 1e6])
    r = ctl.reach(x, ctl.k1, ctl.k2)
    assert np.all(np.isfinite(r))
    assert r[2] == 0.0
    assert np.allclose(r, -ctl.reach(-x, ctl.k1, ctl.k2))
    # beyond the cap the exponential part stays at K₃^cap − 1 (paper-notes decision 2)
    cap_term = ctl.k3[4] ** ctl.sigma_cap[4] - 1.0
    assert r[4] == pytest.approx(ctl.k1[4] + ctl.k2[4] * 1e3 + cap_term)


@pytest.fixture(scope="module")
def s1_runs(robot: RobotModel) -> dict[str, SimResult]:
    sc = load_scenario("paper_s1").replace(duration=10.0)
    return {name: simulate(sc, name, robot) for name in ROWS}


@pytest.fixture(scope="module")
def s2_extreme_runs(robot: RobotModel) -> dict[str, SimResult]:
    """Scenario 2 (large initial errors, arm +20 %) with the disturbance doubled, through its onset at 5 s."""
    sc = load_scenario("paper_s2")
    sc = sc.replace(duration=7.0, disturbance_scale=2.0 * sc.disturbance_scale)
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        return {name: simulate(sc, name, robot) for name in ROWS}


def _run_frictionless_nominal(robot: RobotModel, ctl: SlidingMode, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Scenario 1's reference on the exact nominal plant *without friction* (the law's own model):
    returns t and σ per step."""
    sc = load_scenario("paper_s1")
    plant = make_plant(robot, friction=False)
    joints = SimJointInterface(plant, robot.joint_names, period_s=1e-3, q0=sc.q0, dq0=sc.dq0)
    ref = sc.reference
    steps = round(duration * 1e3)
    sigma = np.zeros((steps, robot.n))
    with joints:
        joints.configure()
        joints.activate()
        state = joints.read()
        ctl.reset(state, ref.sample(0.0))
        for k in range(steps):
            t = k * 1e-3
            joints.write(JointCommand(ctl.update(t, state, ref.sample(t), 1e-3)))
            sigma[k] = ctl.diagnostics()["sigma"]
            state = joints.read()
    return np.arange(steps) * 1e-3, sigma


def test_sigma_reaches_zero_within_the_derived_time_bound(robot: RobotModel) -> None:
    """On its own (nominal, frictionless) model the law gives σ̇ = −reach(σ) with |reach(σ)| ≥ K₁ while
    σ ≠ 0, so |σᵢ| reaches ε no later than |σᵢ(0)|/K₁ᵢ. Allowances for the 1 kHz discretisation: 3 steps
    of delay, and ε = 4·dt·(K₁ + K₂√|σ₀|) (the band a discrete sign law chatters in). The printed sign law
(the paper protocol's ``bounded: false``): the bounded law's boundary layer reaches exponentially."""
    gains = {"k1": [20.0, 20.0, 400.0, 100.0, 1500.0], "k2": [5.0, 5.0, 100.0, 25.0, 400.0],
             "friction_compensation": False}
    ctl = make_controller("configs/controllers/paper/dtsmc_exp.yaml", robot, gains)
    assert isinstance(ctl, SlidingMode)
    t, sigma = _run_frictionless_nominal(robot, ctl, 0.5)
    dt = t[1] - t[0]
    s0 = np.abs(sigma[0])
    bound = s0 / ctl.k1 + 3 * dt
    eps = 4 * dt * (ctl.k1 + ctl.k2 * np.sqrt(s0)) + 1e-3
    for i in range(robot.n):
        reached = np.nonzero(np.abs(sigma[:, i]) < eps[i])[0]
        assert reached.size, f"joint {i}: σ never below {eps[i]:.3g}"
        assert t[reached[0]] <= bound[i], f"joint {i}: reached at {t[reached[0]]:.3f} s > {bound[i]:.3f} s"
        # and it stays in the band afterwards (sliding), up to the same discretisation allowance
        assert np.abs(sigma[reached[0] :, i]).max() < 2 * eps[i], f"joint {i} left the band"


@pytest.mark.parametrize("name", ROWS)
def test_every_row_converges_on_scenario_1(name: str, s1_runs: dict[str, SimResult]) -> None:
    r = s1_runs[name]
    assert not r.diverged
    e = np.abs(r.e)
    early, late = e[r.t < 1.0].max(), e[r.t >= 8.0].max()
    # the sliding dynamics (α₁ = 1.5, α₂ = 0.75 /s) bring a ~1 rad error below a few hundredths in 8 s
    assert late < 0.05 and late < 0.05 * early


@pytest.mark.parametrize("name", DYNAMIC)
def test_dynamic_rows_have_continuous_torque(name: str, s2_extreme_runs: dict[str, SimResult],
                                             s1_runs: dict[str, SimResult], robot: RobotModel) -> None:
    """|Δu| per step ≤ u̇ bound × dt (u = ∫u̇ with u̇ clipped to the torque-rate limit), even in the
    hardest case."""
    for r in (s1_runs[name], s2_extreme_runs[name]):
        du = np.abs(np.diff(r.tau, axis=0))
        dt = r.t[1] - r.t[0]
        assert np.all(du <= robot.torque_rate_limit * dt * (1 + 1e-9) + 1e-12)


def test_smc_torque_is_not_rate_bounded(s1_runs: dict[str, SimResult], robot: RobotModel) -> None:
    """Classical SMC sets u from sign(s): it jumps by more than any rate bound allows in one step."""
    r = s1_runs["smc"]
    du = np.abs(np.diff(r.tau, axis=0)).max(axis=0)
    assert np.any(du > robot.torque_rate_limit * (r.t[1] - r.t[0]))


@pytest.mark.parametrize("name", ROWS)
def test_no_nan_or_overflow_under_scenario_2_with_double_disturbance(name: str, s2_extreme_runs: dict[str, SimResult],
                                                                     robot: RobotModel) -> None:
    r = s2_extreme_runs[name]  # computed under np.errstate(over/invalid/divide="raise")
    assert np.all(np.isfinite(r.tau))
    assert np.all(np.abs(r.tau) <= robot.torque_peak + 1e-12)
    for key, v in r.diagnostics.items():
        assert np.all(np.isfinite(v)), key


def test_adaptive_gains_stay_in_their_projection_bounds(s2_extreme_runs: dict[str, SimResult],
                                                       robot: RobotModel) -> None:
    ctl = make_controller("adtsmc_exp", robot)
    assert isinstance(ctl, SlidingMode) and ctl.elm is not None
    cfg = ctl.elm.cfg
    d = s2_extreme_runs["adtsmc_exp"].diagnostics
    assert np.all(d["K1"] >= cfg.k1_min - 1e-12) and np.all(d["K1"] <= cfg.k1_max + 1e-12)
    assert np.all(d["K2"] >= cfg.k2_min - 1e-12) and np.all(d["K2"] <= cfg.k2_max + 1e-12)
    assert np.any(d["K1"][-1] > d["K1"][0])  # sustained error made them grow


def test_reset_restores_the_initial_state(robot: RobotModel) -> None:
    """Two runs of the same instance are bit-identical: integrator, filter and ELM weights are reset."""
    sc = load_scenario("paper_s2").replace(duration=0.6)
    ctl = make_controller("adtsmc_exp", robot)
    a = simulate(sc, ctl, robot)
    b = simulate(sc, ctl, robot)
    assert np.array_equal(a.tau, b.tau)
    assert np.array_equal(a.diagnostics["K1"], b.diagnostics["K1"])


def test_dynamic_law_starts_at_the_equivalent_torque(robot: RobotModel) -> None:
    """u(0) = M(q̈_d − α₁ė) + h + f: the static equivalent torque, not zero (the arm must not drop)."""
    ctl = make_controller("dsmc", robot)
    assert isinstance(ctl, SlidingMode)
    q, dq = np.full(5, 0.4), np.zeros(5)
    ref = Reference.hold(q)
    ctl.reset(_state(q, dq), ref)
    assert np.allclose(ctl.u, robot.gravity(q))


def test_config_errors_name_the_key(robot: RobotModel, tmp_path) -> None:  # type: ignore[no-untyped-def]
    base = "type: sliding_mode\nparams:\n  law: dynamic\n  alpha1: 1.5\n  alpha2: 0.75\n  k1: 9.5\n  k2: 7.1\n"
    cases = {"  gamma: 2.5\n": "gamma", "  gamma: 1.3\n  exponential: true\n  k3: 0.9\n": "k3",
             "  gamma: 1.3\n  gain: 3\n": "gain", "  gamma: 1.3\n  gains: elm\n": "elm"}
    for extra, key in cases.items():
        p = tmp_path / "bad.yaml"
        p.write_text(base + extra)
        with pytest.raises(ConfigError, match=key):
            make_controller(p, robot)


def test_gain_errors_name_the_entry_its_joint_and_the_value(robot: RobotModel, tmp_path) -> None:  # type: ignore[no-untyped-def]
    base = "type: sliding_mode\nparams:\n  law: dynamic\n  alpha1: 1.5\n  alpha2: 0.75\n  gamma: 1.3\n  k2: 7.1\n"
    elm = ("  gains: elm\n  elm:\n    eta: 1.0\n    k1_min: 1.0\n    k1_max: [5, 5, 5, 0.5, 5]\n"
           "    k2_min: 1.0\n    k2_max: 5.0\n")
    cases = {
        "  k1: [9.5, 9.5, 9.5, -1.0, 9.5]\n": "params.k1[3]: value -1 (joint elbow_flexion) must be >= 0",
        "  k1: 9.5\n  exponential: true\n  k3: 0.9\n": "params.k3: value 0.9 must be > 1",
        "  k1: 9.5\n" + elm: "params.elm.k1_min: k1_min 1 exceeds k1_max 0.5 (entry 3)",
    }
    for extra, message in cases.items():
        p = tmp_path / "bad.yaml"
        p.write_text(base + extra)
        with pytest.raises(ConfigError, match=re.escape(message)):
            make_controller(p, robot)


@pytest.mark.parametrize("name", ["dsmc", "adtsmc_exp"])
@pytest.mark.parametrize("bad_dt", [0.0, -1e-3])
def test_a_non_positive_dt_holds_u_and_does_not_become_the_control_period(name: str, bad_dt: float,
                                                                         robot: RobotModel) -> None:
    """A cycle in which no time has passed (dt ≤ 0) integrates nothing: u and the ELM gains stay, and the
    next cycle of a real period still advances u by period · u̇ (the period is the shortest *positive*
    dt): dt = 0 taken as the period would freeze ∫u̇ for the rest of the run, and a negative dt would make
    it integrate backwards."""
    ref = Reference(np.full(5, 0.3), np.full(5, 0.2), np.full(5, -0.1), np.full(5, 0.05))
    state = _state(ref.q + np.array([0.02, -0.01, 0.015, -0.02, 0.01]), ref.dq.copy())
    ctl = make_controller(name, robot)
    assert isinstance(ctl, SlidingMode)
    ctl.reset(state, ref)
    adapted = False
    for dt in (bad_dt, 1e-3, 1e-3, bad_dt, 1e-3, bad_dt, 1e-3):
        u_before = ctl.u.copy()
        weights_before = None if ctl.elm is None else (ctl.elm.w.copy(), ctl.elm.b.copy())
        if dt > 0.0:  # a real period brings a new measurement (of the same values)
            state.stamp_ns += round(dt * 1e9)
        u = ctl.update(0.0, state, ref, dt)
        assert np.all(np.isfinite(u))
        if dt <= 0.0:
            np.testing.assert_array_equal(u, u_before)
            if ctl.elm is not None and weights_before is not None:  # the weights did not adapt
                np.testing.assert_array_equal(ctl.elm.w, weights_before[0])
                np.testing.assert_array_equal(ctl.elm.b, weights_before[1])
        else:
            u_dot = ctl.diagnostics()["u_dot"]
            assert np.any(u_dot != 0.0)
            np.testing.assert_allclose(u - u_before, dt * u_dot, rtol=1e-9, atol=1e-12)
            adapted |= ctl.elm is not None and not np.array_equal(ctl.elm.b, weights_before[1])
    assert adapted or ctl.elm is None  # σ left the dead zone, so the ELM check above was not vacuous


@pytest.mark.parametrize("name", ["dsmc", "adtsmc_exp"])
def test_the_measurement_reset_started_from_is_not_differenced_again(name: str, robot: RobotModel) -> None:
    """simulate and the runtime hand the first update the very state reset() started from. Differenced over
    one period it reads Δq̇ = 0 as a deceleration (a spurious residual of about −0.22 × the model's q̈, which
    kicked σ in the first cycle): an unchanged stamp is no new measurement, so the estimate stays the
    model's. The next, new measurement is differenced as usual."""
    ref = Reference(np.full(5, 0.3), np.full(5, 0.2), np.full(5, -0.1), np.full(5, 0.05))
    state = _state(ref.q + np.array([0.02, -0.01, 0.015, -0.02, 0.01]), ref.dq.copy())
    ctl = make_controller(name, robot)
    assert isinstance(ctl, SlidingMode)
    ctl.reset(state, ref)
    ctl.update(0.0, state, ref, 1e-3)
    np.testing.assert_array_equal(ctl.accel.residual, 0.0)
    later = _state(state.q + 1e-3 * state.dq, state.dq + 0.05)
    later.stamp_ns = state.stamp_ns + 1_000_000
    ctl.update(1e-3, later, ref, 1e-3)
    assert np.all(ctl.accel.residual != 0.0)  # a new measurement: differenced


@pytest.mark.parametrize("member", ["rehab_family#1", "rehab_family#2", "rehab_family#6", "rehab_family#7"])
def test_the_learned_disturbance_lowers_the_error_a_model_error_leaves(member: str, robot: RobotModel) -> None:
    """Without learning, a payload (#1, #6) or a mass and length error (#2, #7) leaves σ ≈ Δ/λ on the
    moving arm for as long as it moves; the ELM's learned disturbance drives σ towards 0 (docs/controllers.md,
    "The learned lumped disturbance"), so over the run's last quarter the shipped ADTSMC's RMS error is
    below the same law's with ``disturbance_rate: 0``."""
    elm = dict(read_yaml(controller_config_path("adtsmc_exp"))["params"]["elm"])
    assert elm.get("disturbance_rate", 0.0) > 0.0, "the shipped ADTSMC learns the disturbance"
    sc = load_scenario(member)
    rms = {}
    for rate in (elm["disturbance_rate"], 0.0):
        ctl = make_controller("adtsmc_exp", robot, {"elm": dict(elm, disturbance_rate=rate)})
        r = simulate(sc, ctl, robot)
        rms[rate] = tracking_indices(r.t, r.q, r.q_d, r.tau, robot.torque_peak, robot.torque_rate_limit)["RMS_Q4"]
    assert rms[elm["disturbance_rate"]] < rms[0.0]


def test_nothing_is_learned_during_the_shaped_approach(robot: RobotModel) -> None:
    """The shaped approach from scenario 2's errors of up to 4.9 rad is a one-off transient on a +20 % arm:
    the features cannot tell its accelerations apart, so what Δ̂ learned there would be wind-up once the
    move ends. Δ̂ stays exactly 0 while the approach runs, and learns once it has ended."""
    ctl = make_controller("adtsmc_exp", robot)
    assert isinstance(ctl, SlidingMode) and ctl.approach is not None and ctl.elm is not None
    assert ctl.elm.cfg.disturbance_rate > 0.0, "the shipped ADTSMC learns the disturbance"
    r = simulate(load_scenario("paper_s2").replace(duration=3.0), ctl, robot)
    duration = float(ctl.approach.move.duration.max())
    assert 0.1 < duration < 1.0
    d_hat = r.diagnostics["d_hat"]
    assert not d_hat[r.t < duration].any()
    assert np.abs(d_hat[r.t > duration + 0.5]).max() > 0.0


def test_a_learned_disturbance_faster_than_its_critical_damping_is_refused(robot: RobotModel, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Γ ≤ λ²/4 (``disturbance_limit``), and only with the bounded law whose clamp holds Δ̂."""
    cfg = read_yaml(controller_config_path("adtsmc_exp"))
    elm = dict(cfg["params"]["elm"])
    pole = 100.0
    make_controller("adtsmc_exp", robot, {"reach_pole": pole, "elm": dict(elm, disturbance_rate=pole**2 / 4)})
    with pytest.raises(ConfigError, match=r"params\.elm: disturbance_rate 2501 exceeds reach_pole²/4 = 2500"):
        make_controller("adtsmc_exp", robot, {"reach_pole": pole, "elm": dict(elm, disturbance_rate=2501.0)})
    unbounded = {k: v for k, v in cfg["params"].items() if k not in ("reach_pole", "reach_share")}
    unbounded.update(bounded=False, elm=dict(elm, disturbance_rate=1.0))
    path = tmp_path / "unbounded.yaml"
    path.write_text(yaml.safe_dump(dict(cfg, params=unbounded), allow_unicode=True))
    with pytest.raises(ConfigError, match="disturbance_rate needs the bounded law"):
        make_controller(path, robot)
