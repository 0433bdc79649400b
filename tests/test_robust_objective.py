"""The robust tuning objective (exort.research.robust): CVaR, target margins, budgets, and a seeded search."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from exort.config import read_yaml
from exort.controllers import controller_config_path
from exort.model import RobotModel
from exort.research.knobs import knob_profiles, search_space
from exort.research.robust import (
    FAILED_PENALTY,
    VIOLATION_CAP,
    RobustObjective,
    budget_excess,
    cvar,
    disturbed,
    margin,
    robust_score,
    violation,
)
from exort.research.scenario import load_scenario
from exort.research.tuning import tune

REF = {"ISE": 2.0, "PEAK_E5": 0.1, "ISE_5": 0.4, "TV": 50.0, "SATURATED": 0.0, "failed": 0.0}


@pytest.mark.parametrize("values", [[3.0], [1.0, 5.0, 2.0, 4.0], list(np.linspace(0.1, 9.0, 17))])
def test_cvar_is_the_mean_of_the_worst_tail(values: list[float]) -> None:
    worst = sorted(values, reverse=True)
    assert cvar(values, 1.0) == pytest.approx(float(np.mean(values)))
    assert cvar(values, 1e-9) == worst[0]  # the worst case
    assert np.mean(values) <= cvar(values, 0.3) <= worst[0]
    assert cvar(values, 0.3) == pytest.approx(float(np.mean(worst[: math.ceil(0.3 * len(values))])))


def test_the_margin_is_one_exactly_at_the_targets() -> None:
    at = dict(REF, ISE_5=0.5 * REF["ISE_5"])  # ISE and PEAK_E5 equal PD's, ISE_5 half of it
    assert margin(at, REF, True) == pytest.approx(1.0)
    assert margin(REF, REF, False) == pytest.approx(1.0)
    assert margin(REF, REF, True) == pytest.approx(2.0)  # PD's own ISE_5 is twice the target
    worse = dict(at, PEAK_E5=3.0 * REF["PEAK_E5"])
    assert margin(worse, REF, True) == pytest.approx(3.0)  # the largest ratio rules
    assert margin(dict(at, PEAK_E5=float("nan")), REF, True) == math.inf


def test_the_budgets_cost_nothing_within_and_grow_beyond() -> None:
    assert budget_excess(dict(REF, TV=2.0 * REF["TV"], SATURATED=0.01), REF) == pytest.approx(0.0)
    assert budget_excess(dict(REF, TV=3.0 * REF["TV"]), REF) == pytest.approx(0.5)
    assert budget_excess(dict(REF, SATURATED=0.03), REF) == pytest.approx(2.0)
    assert budget_excess(dict(REF, TV=float("nan")), REF) == math.inf


def test_a_failed_run_scores_the_penalty_plus_the_mean_violation() -> None:
    failed = dict(REF, failed=1.0, PEAK_E5=1.5)  # three times the 0.5 rad failure bound
    assert robust_score([REF, failed], [REF, REF], [False, False]) == pytest.approx(FAILED_PENALTY + 1.5)
    blown = dict(REF, failed=1.0, PEAK_E5=float("nan"))
    assert robust_score([blown, failed], [REF, REF], [False, False]) == pytest.approx(
        FAILED_PENALTY + (VIOLATION_CAP + 3.0) / 2)
    assert robust_score([REF, REF], [REF, REF], [False, False]) == pytest.approx(1.0)


run_indices_strategy = st.fixed_dictionaries({
    "ISE": st.floats(1e-4, 1e3), "PEAK_E5": st.floats(1e-4, 50.0), "ISE_5": st.floats(1e-5, 1e3),
    "TV": st.floats(1.0, 1e5), "SATURATED": st.floats(0.0, 1.0)})


@given(st.lists(run_indices_strategy, min_size=1, max_size=4), st.integers(0, 3), st.floats(0.5001, 50.0),
       st.floats(1.0, 4.0))
def test_a_failed_trial_scores_within_the_penalty_band_and_worse_for_a_larger_error(
        runs: list[dict[str, float]], k: int, peak: float, factor: float) -> None:
    """Whatever the other runs' indices: J ∈ [penalty, penalty + cap], and a failed run's larger error after
    5 s (over the 0.5 rad that failed it) never scores better (Deb's constraint ranking)."""
    bad = [dict(ix, failed=0.0) for ix in runs]
    i = k % len(bad)
    bad[i] = dict(bad[i], failed=1.0, PEAK_E5=peak)
    refs, flags = [REF] * len(bad), [True] * len(bad)
    j_bad = robust_score(bad, refs, flags)
    assert FAILED_PENALTY <= j_bad <= FAILED_PENALTY + VIOLATION_CAP
    worse = list(bad)
    worse[i] = dict(bad[i], PEAK_E5=factor * bad[i]["PEAK_E5"])
    assert robust_score(worse, refs, flags) >= j_bad
    assert 0.0 <= violation(worse[i]) <= VIOLATION_CAP


def test_disturbed_scenarios_are_s2_and_the_uncertain_members() -> None:
    assert disturbed(load_scenario("paper_s2")) and not disturbed(load_scenario("paper_s1"))
    kinds = [disturbed(load_scenario(f"rehab_family#{k}")) for k in range(5)]
    assert kinds == [True, True, True, False, False]  # step load, payload, model error; fast, sensing


def test_pd_scores_itself_at_its_own_ratios(robot: RobotModel) -> None:
    """The yardstick measured against itself: every ratio 1, ISE_5's 2 on a disturbed scenario."""
    members = [load_scenario(f"rehab_family#{k}").replace(duration=5.5) for k in (1, 3)]
    params = dict(read_yaml(controller_config_path("pd_gravity"))["params"])
    knobs = search_space(params, "pd_gravity")
    obj = RobustObjective("pd_gravity", params, knobs, members, RobustObjective.reference(members, robot),
                          knob_profiles(robot, params, knobs), robot)
    assert obj.score(params, members[1:], obj.yardstick[1:]) == pytest.approx(1.0)
    assert obj.score(params) == pytest.approx(2.0)  # CVaR of (2, 1) over its worst one


def test_robust_tuning_is_deterministic_for_a_seed() -> None:
    """The same seed gives the same search under the CVaR objective; another seed another one."""
    train = [load_scenario("rehab_family#1").replace(duration=5.2)]
    runs = [tune("pd_gravity", train, train[0], population=5, generations=1, seed=seed, objective="cvar",
                 report=lambda _line: None) for seed in (3, 3, 4)]
    assert runs[0].params == runs[1].params and runs[0].train_score == runs[1].train_score
    assert runs[0].evaluations == runs[1].evaluations and runs[0].objective == "cvar"
    assert runs[2].params != runs[0].params
