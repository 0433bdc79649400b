"""The differential-evolution sampler (``exort.research.de``): proposals stay in the box, selection never
worsens a slot, a trial reads only earlier generations, and DE improves on its random first generation."""

from __future__ import annotations

import math

import numpy as np
import optuna
from hypothesis import given, settings
from hypothesis import strategies as st
from optuna.distributions import FloatDistribution
from optuna.trial import TrialState, create_trial

from exort.research.de import from_unit, population, propose, score, slot_of, to_unit
from exort.research.study import generation_end, make_sampler

SPACE = {"a": FloatDistribution(0.5, 3000.0, log=True), "b": FloatDistribution(0.05, 300.0, log=True),
         "c": FloatDistribution(1.01, 3.0)}
unit = st.floats(0.0, 1.0)


@settings(max_examples=200, deadline=None)
@given(dim=st.integers(1, 6), rows=st.integers(3, 8), seed=st.integers(0, 2**32 - 1),
       f=st.floats(0.0, 2.0), cr=st.floats(0.0, 1.0), data=st.data())
def test_a_proposal_stays_inside_the_box(dim: int, rows: int, seed: int, f: float, cr: float,
                                         data: st.DataObject) -> None:
    target = np.array(data.draw(st.lists(unit, min_size=dim, max_size=dim)))
    donors = np.array(data.draw(st.lists(st.lists(unit, min_size=dim, max_size=dim), min_size=rows, max_size=rows)))
    u = propose(np.random.default_rng(seed), target, donors, f, cr)
    assert u.shape == target.shape and np.all((u >= 0.0) & (u <= 1.0))
    for v in u:
        for dist in SPACE.values():
            assert dist.low <= from_unit(float(v), dist) <= dist.high


def _trial(number: int, a: float, value: float, pruned: bool) -> optuna.trial.FrozenTrial:
    trial = create_trial(params={"a": a}, distributions={"a": SPACE["a"]}, value=None if pruned else value,
                         intermediate_values={0: value}, state=TrialState.PRUNED if pruned else TrialState.COMPLETE)
    trial.number = number
    return trial


@settings(max_examples=200, deadline=None)
@given(size=st.integers(4, 7), generations=st.integers(1, 5), data=st.data())
def test_selection_never_worsens_a_slot(size: int, generations: int, data: st.DataObject) -> None:
    """After each generation a slot holds the best of its trials so far (trial 0 is slot 0's first), so
    its value never rises; a pruned trial competes with its running J."""
    n = generation_end(generations, size)
    values = data.draw(st.lists(st.floats(0.0, 1e3), min_size=n, max_size=n))
    pruned = data.draw(st.lists(st.booleans(), min_size=n, max_size=n))
    trials = [_trial(i, 1.0 + i, v, p) for i, (v, p) in enumerate(zip(values, pruned, strict=True))]
    before = [math.inf] * size
    for g in range(generations + 1):
        slots = population(trials, size, generation_end(g, size), {"a": SPACE["a"]})
        for i, member in enumerate(slots):
            mine = [t for t in trials[:generation_end(g, size)] if slot_of(t.number, size)[1] == i]
            assert (member is None) == (not mine)
            if member is not None:
                assert member.value <= before[i] and member.value == min(score(t) for t in mine)  # type: ignore[type-var]
                before[i] = member.value


def _sphere(params: dict[str, float]) -> float:
    """A bowl in the unit box, its bottom off the centre where trial 0 is."""
    return sum((to_unit(params[k], d) - 0.3) ** 2 for k, d in SPACE.items())


def _search(seed: int, size: int, generations: int) -> optuna.Study:
    """A study asked and told as ``exort.research.study.Search`` does, on a cheap function."""
    study = optuna.create_study()
    study.enqueue_trial({k: math.sqrt(d.low * d.high) for k, d in SPACE.items()})
    for g in range(generations + 1):
        asked = []
        while len(study.trials) < generation_end(g, size):
            study.sampler = make_sampler("de", seed, len(study.trials), size)
            asked.append(study.ask(SPACE))
        for trial in asked:
            study.tell(trial, _sphere(trial.params))
    return study


def test_a_trial_reads_only_earlier_generations_and_de_improves() -> None:
    """Generation 2's trials are the same whichever of them were told first; a seed fixes the search; the
    best after 19 DE generations is under a fifth of the random first generation's best."""
    size = 6
    study = _search(0, size, 20)
    again = optuna.create_study()
    again.add_trials(study.trials[:generation_end(2, size) - 1])  # generation 2 but its last trial
    again.sampler = make_sampler("de", 0, len(again.trials), size)
    assert again.ask(SPACE).params == study.trials[generation_end(2, size) - 1].params
    assert [t.params for t in _search(0, size, 20).trials] == [t.params for t in study.trials]
    first = min(t.value for t in study.trials[1:generation_end(1, size)])  # type: ignore[type-var]
    assert study.best_value < first / 5
    for t in study.trials:
        assert all(SPACE[k].low <= v <= SPACE[k].high for k, v in t.params.items())
