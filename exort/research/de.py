"""Differential evolution (DE/rand/1/bin) as an Optuna sampler, in the generations of ``exort.research.study``.

The study's trials are slots: trial 0 (the config's gains) and then, in each generation g ≥ 1, one trial per
slot i (trial ``1 + (g - 1)·P + i``, P the population). A slot's member is the best of its finished trials
so far, trial 0 counting as slot 0's first: each new trial replaces it when its J is lower or equal
(Storn and Price's selection, so a slot's value never rises). A pruned trial counts with its running J,
as CMA-ES ranks it; it was worse than the earlier generations' median, so it seldom wins a slot.

Generation 1 draws its trials uniformly in the box (slot 0's against trial 0). Trial i of a later
generation mutates and crosses over the population the earlier generations left: donors r1, r2, r3
distinct slots other than i, mutant v = x_r1 + F·(x_r2 − x_r3), and each coordinate is v's with
probability CR (one, drawn, always is), else the target x_i's. Coordinates are the knobs' log-scaled
box mapped to [0, 1]; one that leaves it is set halfway between the target's and the bound it crossed.
The sampler is made afresh per trial and seeded by (seed, trial number) and reads only trials of earlier
generations, so a seed gives one search however it was stopped and resumed. Where a slot has no member
(a joined study whose earlier trial still runs) its trial is drawn uniformly, as in generation 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import optuna
from optuna.distributions import BaseDistribution, FloatDistribution
from optuna.trial import FrozenTrial, TrialState

F = 0.8  # the differential weight: the mutant's step along the donors' difference
CR = 0.9  # the crossover rate: the chance that a coordinate comes from the mutant
MIN_POPULATION = 4  # a target and three distinct donors


@dataclass(frozen=True)
class Member:
    """A slot's member: the trial, its J (running J if pruned) and its point in the unit box."""

    number: int
    value: float
    u: np.ndarray


def generation_of(number: int, population: int) -> int:
    """The generation of trial ``number`` in a study (trial 0 is generation 0; ``exort.research.study``)."""
    return 0 if number == 0 else 1 + (number - 1) // population


def generation_end(generation: int, population: int) -> int:
    """The number of trials once ``generation`` is complete."""
    return 1 + generation * population


def slot_of(number: int, population: int) -> tuple[int, int]:
    """(generation, slot) of trial ``number``: trial 0 is generation 0 in slot 0."""
    generation = generation_of(number, population)
    return generation, 0 if number == 0 else number - generation_end(generation - 1, population)


def score(trial: FrozenTrial) -> float | None:
    """The J selection compares: a complete trial's value, a pruned one's running J; None for others."""
    if trial.state == TrialState.COMPLETE:
        return trial.value
    if trial.state == TrialState.PRUNED and trial.intermediate_values:
        return trial.intermediate_values[max(trial.intermediate_values)]
    return None


def to_unit(value: float, dist: FloatDistribution) -> float:
    """``value`` of ``dist`` in [0, 1] (log-scaled when the distribution is)."""
    lo, hi, x = (math.log(v) for v in (dist.low, dist.high, value)) if dist.log else (dist.low, dist.high, value)
    return 0.0 if hi == lo else (x - lo) / (hi - lo)


def from_unit(u: float, dist: FloatDistribution) -> float:
    """The value of ``dist`` at ``u`` in [0, 1], clipped to its range against rounding."""
    lo, hi = (math.log(dist.low), math.log(dist.high)) if dist.log else (dist.low, dist.high)
    x = lo + u * (hi - lo)
    return min(max(math.exp(x) if dist.log else x, dist.low), dist.high)


def population(trials: Sequence[FrozenTrial], size: int, before: int,
               space: dict[str, FloatDistribution]) -> list[Member | None]:
    """Each slot's member after selection over the finished trials numbered below ``before``."""
    slots: list[Member | None] = [None] * size
    for trial in sorted(trials, key=lambda t: t.number):
        value = score(trial)
        if trial.number >= before or value is None or not space.keys() <= trial.params.keys():
            continue
        _, i = slot_of(trial.number, size)
        held = slots[i]
        if held is None or value <= held.value:
            slots[i] = Member(trial.number, value, np.array([to_unit(trial.params[k], d) for k, d in space.items()]))
    return slots


def propose(rng: np.random.Generator, target: np.ndarray, donors: np.ndarray, f: float = F,
            cr: float = CR) -> np.ndarray:
    """DE/rand/1/bin's trial point for ``target`` from three distinct rows of ``donors`` (all in [0, 1])."""
    r1, r2, r3 = donors[rng.choice(len(donors), 3, replace=False)]
    mutant = r1 + f * (r2 - r3)
    cross = rng.random(target.size) < cr
    cross[rng.integers(target.size)] = True
    u = np.where(cross, mutant, target)
    u = np.where(u < 0.0, target / 2.0, u)
    return np.where(u > 1.0, (target + 1.0) / 2.0, u)


class DESampler(optuna.samplers.BaseSampler):
    """DE/rand/1/bin over a study's generations of ``population`` trials (module docstring); ``seed`` seeds
    this trial's draws. Float parameters are sampled jointly; any other kind uniformly, on its own."""

    def __init__(self, population: int, seed: int, f: float = F, cr: float = CR) -> None:
        if population < MIN_POPULATION:
            raise ValueError(f"population {population}: differential evolution needs at least {MIN_POPULATION}")
        self._population, self._f, self._cr = population, f, cr
        self._rng = np.random.default_rng(seed)
        self._independent = optuna.samplers.RandomSampler(seed=seed)

    def infer_relative_search_space(self, study: optuna.Study, trial: FrozenTrial) -> dict[str, BaseDistribution]:
        space = optuna.search_space.intersection_search_space(
            study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)), include_pruned=True)
        return {k: d for k, d in sorted(space.items()) if isinstance(d, FloatDistribution) and d.step is None}

    def sample_relative(self, study: optuna.Study, trial: FrozenTrial,
                        search_space: dict[str, BaseDistribution]) -> dict[str, Any]:
        if trial.number == 0 or not search_space:
            return {}
        space = {k: d for k, d in search_space.items() if isinstance(d, FloatDistribution)}
        generation, slot = slot_of(trial.number, self._population)
        before = generation_end(generation - 1, self._population)
        members = population(study.get_trials(deepcopy=False), self._population, before, space)
        target = members[slot]
        donors = [m.u for i, m in enumerate(members) if m is not None and i != slot]
        if generation == 1 or target is None or len(donors) < 3:
            u = self._rng.random(len(space))
        else:
            u = propose(self._rng, target.u, np.array(donors), self._f, self._cr)
        return {k: from_unit(float(v), d) for (k, d), v in zip(space.items(), u, strict=True)}

    def sample_independent(self, study: optuna.Study, trial: FrozenTrial, param_name: str,
                           param_distribution: BaseDistribution) -> Any:
        return self._independent.sample_independent(study, trial, param_name, param_distribution)
