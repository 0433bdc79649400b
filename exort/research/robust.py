"""The robust tuning objective (``exort tune --objective cvar``): the tail of issue 16's target margins.

Every run is measured against the shipped ``pd_gravity`` on the same scenario (``BASELINE``, the issue's fixed
yardstick, computed once). Its *margin* is the largest of the issue's ratios, each 1 at its target:

    m = max( ISE/ISE_PD,  PEAK_E5/PEAK_E5_PD,  2·ISE_5/ISE_5_PD  [disturbed scenarios only] )

so m ≤ 1 exactly when the run meets the tracking targets. The objective over the scenarios is

    J = CVaR_β(m) + W_BUDGET · mean( max(0, TV/(2·TV_PD) − 1) + max(0, SATURATED/1 % − 1) )

CVaR_β the mean of the worst ⌈β·n⌉ margins (β = ``BETA``; n = 1: the margin itself), and the budget terms zero
while TV ≤ 2 × PD's and SATURATED ≤ 1 %. A trial with a failed run (non-finite, diverged, or |e| > 0.5 rad after
5 s) scores ``FAILED_PENALTY`` plus its mean violation: PEAK_E5/0.5 rad on each failed run, ``VIOLATION_CAP``
on a diverged or non-finite one, 0 on the others. So a passing trial ranks before every failed one (unless its
budgets are overrun a hundredfold, J ≥ 1000), and among failed ones the search is led towards feasibility
instead of meeting a flat penalty (Deb's constraint ranking). Why not X = ISE/F* − 1: a family member starts
on its reference, so its floor F* is 0 and X is undefined; the margin is the target itself. Every row, PD + g
included, is scored the same way. Nothing here runs in a control loop.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from exort.controllers import make_controller
from exort.model import RobotModel
from exort.research.metrics import FAIL_RAD, failure, tracking_indices
from exort.research.scenario import Scenario
from exort.research.simulate import SimResult, simulate
from exort.research.tuning import Objective

BASELINE = "pd_gravity"
BETA = 0.3
W_BUDGET = 10.0
FAILED_PENALTY = 1000.0
VIOLATION_CAP = 10.0  # a failed run's violation at most: a diverged or non-finite run's
SATURATED_BUDGET = 0.01
TV_FACTOR = 2.0
ISE5_FACTOR = 0.5
DISTURBED_KINDS = ("step_load", "payload", "model_error")


def disturbed(sc: Scenario) -> bool:
    """Whether the ISE_5 target applies: paper scenario 2, or a step-load, payload or model-error member."""
    return sc.name == "paper_s2" or any(f"{k} member" in sc.description for k in DISTURBED_KINDS)


def run_indices(sc: Scenario, r: SimResult, robot: RobotModel) -> dict[str, float]:
    """The indices of ``exort compare`` for one run, with ``failed`` as 0.0 or 1.0."""
    ix = tracking_indices(r.t, r.q, r.q_d, r.tau, robot.torque_peak, robot.torque_rate_limit, sc.step_onsets)
    ix["failed"] = float(failure(r.t, r.q, r.q_d, r.tau, r.diverged) is not None)
    return ix


def margin(ix: dict[str, float], ref: dict[str, float], is_disturbed: bool) -> float:
    """The largest target ratio of the module docstring (1 at the targets; inf when one is undefined)."""
    ratios = [ix["ISE"] / ref["ISE"], ix["PEAK_E5"] / ref["PEAK_E5"]]
    if is_disturbed:
        ratios.append(ix["ISE_5"] / (ISE5_FACTOR * ref["ISE_5"]))
    return max(ratios) if all(math.isfinite(r) for r in ratios) else math.inf


def budget_excess(ix: dict[str, float], ref: dict[str, float]) -> float:
    """How far TV and SATURATED are over their budgets (0 within both)."""
    ratios = (ix["TV"] / (TV_FACTOR * ref["TV"]), ix["SATURATED"] / SATURATED_BUDGET)
    if not all(math.isfinite(r) for r in ratios):
        return math.inf
    return sum(max(0.0, r - 1.0) for r in ratios)


def cvar(values: Sequence[float], beta: float = BETA) -> float:
    """The mean of the worst ⌈β·n⌉ values (at least one)."""
    worst = np.sort(np.asarray(values, dtype=float))[::-1]
    return float(worst[: max(1, math.ceil(beta * len(worst)))].mean())


def violation(ix: dict[str, float]) -> float:
    """How far one run is from feasible: 0 unless it failed; PEAK_E5 / ``FAIL_RAD`` (over 1) when it failed on
    its error, ``VIOLATION_CAP`` when it failed otherwise (non-finite, or no error to measure)."""
    if not ix["failed"]:
        return 0.0
    excess = ix["PEAK_E5"] / FAIL_RAD
    return min(excess, VIOLATION_CAP) if math.isfinite(excess) and excess > 1.0 else VIOLATION_CAP


def robust_score(indices: Sequence[dict[str, float]], refs: Sequence[dict[str, float]],
                 disturbed_flags: Sequence[bool]) -> float:
    """J of the module docstring from each scenario's indices, its yardstick's and whether it is disturbed."""
    if any(ix["failed"] for ix in indices):
        return FAILED_PENALTY + float(np.mean([violation(ix) for ix in indices]))
    margins = [margin(ix, ref, d) for ix, ref, d in zip(indices, refs, disturbed_flags, strict=True)]
    excess = [budget_excess(ix, ref) for ix, ref in zip(indices, refs, strict=True)]
    j = cvar(margins) + W_BUDGET * float(np.mean(excess))
    return j if math.isfinite(j) else FAILED_PENALTY + VIOLATION_CAP  # an index undefined: ranked as diverged


class RobustObjective(Objective):
    """The CVaR objective over the training scenarios (picklable, like ``Objective``)."""

    @staticmethod
    def reference(scenarios: Sequence[Scenario], robot: RobotModel) -> list[dict[str, float]]:
        """The shipped PD + g's indices on each scenario (the margins' yardstick)."""
        return [run_indices(sc, simulate(sc, BASELINE, robot), robot) for sc in scenarios]

    def _running(self, params: dict[str, Any], scenarios: Sequence[Scenario] | None,
                 yardstick: Sequence[dict[str, float]] | None) -> Iterator[float]:
        """J over the scenarios run so far, after each (the pruner's intermediate values); once a run diverges,
        the failed score with that run at ``VIOLATION_CAP``, and no further scenario."""
        scenarios = self.scenarios if scenarios is None else scenarios
        yardstick = self.yardstick if yardstick is None else yardstick
        indices: list[dict[str, float]] = []
        for sc in scenarios:
            r = simulate(sc, make_controller(self.name, self.robot, params), self.robot)
            if r.diverged:
                yield FAILED_PENALTY + (sum(violation(ix) for ix in indices) + VIOLATION_CAP) / (len(indices) + 1)
                return
            indices.append(run_indices(sc, r, self.robot))
            yield robust_score(indices, yardstick[: len(indices)], [disturbed(s) for s in scenarios[: len(indices)]])
