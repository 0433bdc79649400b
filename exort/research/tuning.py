"""Gain tuning on Optuna (``exort tune``; the study: ``exort.research.study``). Offline work, lockstep.

Every row is tuned by the same optimiser, objective and budget over its search space
(``exort.research.knobs``: the reaching/feedback gains, not the surfaces). The objective J (lower is better)
is the mean over the training scenarios of ISE/ISE⁰ + W_TV·TV/TV⁰ + W_CE·CE/CE⁰, ⁰ being the shipped
computed-torque baseline's indices (``YARDSTICK``); a diverged run scores ``DIVERGED_PENALTY``;
``objective="cvar"`` scores with ``exort.research.robust`` instead. The first trial is the config exactly.
The budget is the current config's gains, then ``generations`` generations of ``population`` trials from a
seeded sampler (CMA-ES, TPE or DE), scored scenario by scenario so that a hopeless trial is pruned; the tuned
and the initial gains are both scored on a held-out scenario (``holdout_scenario``). The method in full:
``docs/reproduction.md``; storage, resuming and many workers: ``docs/tuning.md``.

Units: the gains' own (rad/s², rad/s³, N·m/rad, ...); times in s. Nothing here runs in a control loop.
"""

from __future__ import annotations

import copy
import hashlib
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from exort.config import read_yaml
from exort.controllers import controller_config_path, make_controller
from exort.model import RobotModel, load_robot
from exort.research.executors import ExecutorSpec, open_executor
from exort.research.knobs import Knob, apply_knobs, initial_point, knob_profiles, search_space
from exort.research.metrics import tracking_indices
from exort.research.scenario import Scenario
from exort.research.simulate import simulate
from hal.errors import ConfigError

W_TV = 0.02
W_CE = 0.02
DIVERGED_PENALTY = 1000.0
YARDSTICK = "computed_torque"


@dataclass
class Objective:
    """J(params) over the training scenarios (picklable, for the executors' workers). See the module docstring."""

    name: str
    params: dict[str, Any]
    knobs: list[Knob]
    scenarios: list[Scenario]
    yardstick: list[dict[str, float]]
    profiles: dict[str, np.ndarray]
    robot: RobotModel = field(default_factory=load_robot)

    @staticmethod
    def reference(scenarios: Sequence[Scenario], robot: RobotModel) -> list[dict[str, float]]:
        """The yardstick's indices on each scenario (``yardstick_indices``)."""
        return yardstick_indices(scenarios, robot)

    def score(self, params: dict[str, Any], scenarios: Sequence[Scenario] | None = None,
              yardstick: Sequence[dict[str, float]] | None = None) -> float:
        """J of a full parameter set on ``scenarios`` (default: the training ones)."""
        *_, last = self._running(params, scenarios, yardstick)
        return last

    def running(self, values: dict[str, float]) -> Iterator[float]:
        """J so far after each training scenario, for the knob ``values`` (by key); ``DIVERGED_PENALTY`` and
        no further scenario once a run diverges."""
        x = [values[k.key] for k in self.knobs]
        return self._running(apply_knobs(self.params, self.knobs, x, self.profiles), None, None)

    def _running(self, params: dict[str, Any], scenarios: Sequence[Scenario] | None,
                 yardstick: Sequence[dict[str, float]] | None) -> Iterator[float]:
        scenarios = self.scenarios if scenarios is None else scenarios
        yardstick = self.yardstick if yardstick is None else yardstick
        total = 0.0
        for count, (sc, ref) in enumerate(zip(scenarios, yardstick, strict=True), start=1):
            ctl = make_controller(self.name, self.robot, params)
            r = simulate(sc, ctl, self.robot)
            if r.diverged:
                yield DIVERGED_PENALTY
                return
            ix = tracking_indices(r.t, r.q, r.q_d, r.tau)
            j = ix["ISE"] / ref["ISE"] + W_TV * ix["TV"] / ref["TV"] + W_CE * ix["CE"] / ref["CE"]
            total += j if math.isfinite(j) else DIVERGED_PENALTY
            yield total / count


def yardstick_indices(scenarios: Sequence[Scenario], robot: RobotModel) -> list[dict[str, float]]:
    """The computed-torque baseline's indices on each scenario (the objective's normalisation)."""
    out = []
    for sc in scenarios:
        r = simulate(sc, YARDSTICK, robot)
        out.append(tracking_indices(r.t, r.q, r.q_d, r.tau))
    return out


def holdout_scenario(base: Scenario) -> Scenario:
    """A validation case tuning never sees: ``base`` with a faster, phase-shifted, smaller reference,
    a heavier plant (mass ×1.15, length ×1.1, 0.5 kg hand payload), the disturbance ×1.5 and sensor
    noise (0.1 mrad, 2 mrad/s)."""
    wave = copy.deepcopy(base.reference_wave)
    wave.omega = base.reference_wave.omega * 1.3
    wave.amplitude = base.reference_wave.amplitude * 0.8
    wave.phase = base.reference_wave.phase + 0.3
    return base.replace(
        name=f"{base.name}_holdout", reference_wave=wave, mass_scale=1.15, length_scale=1.1, payload=0.5,
        disturbance_scale=1.5 * base.disturbance_scale, noise_q=1e-4, noise_dq=2e-3, seed=base.seed + 101,
    )


@dataclass
class TuneResult:
    """What a tuning run found (``pruned``: of the ``evaluations``)."""

    name: str
    params: dict[str, Any]
    initial_params: dict[str, Any]
    train_score: float
    initial_train_score: float
    validation_score: float
    initial_validation_score: float
    evaluations: int
    pruned: int
    wall_s: float
    knobs: list[Knob]
    scenarios: list[str]
    validation: str
    sampler: str
    population: int
    generations: int
    seed: int
    best_trial: int
    objective: str = "mean"


OBJECTIVES = ("mean", "cvar")


def _objective_class(objective: str) -> type[Objective]:
    """The objective named ``objective`` (``OBJECTIVES``)."""
    if objective == "mean":
        return Objective
    if objective == "cvar":
        from exort.research.robust import RobustObjective

        return RobustObjective
    raise ConfigError(f"no objective {objective!r}: choose one of {', '.join(OBJECTIVES)}")


@dataclass(frozen=True)
class StudySpec:
    """Where the study lives and how it runs: ``storage`` a URL (None: in memory), ``name`` (default: the
    controller's), ``resume``/``join`` an existing one (``exort.research.study.open_search``)."""

    storage: str | None = None
    name: str | None = None
    resume: bool = False
    join: bool = False
    executor: ExecutorSpec = field(default_factory=ExecutorSpec)


def _identity(path: Path, scenarios: Sequence[Scenario], knobs: Sequence[Knob], sampler: str, population: int,
              generations: int, seed: int, objective: str) -> dict[str, Any]:
    """What a resumed or joined study must share with this search."""
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return {"exort_tune": 1, "controller": path.stem, "controller_sha256": digest,
            "scenarios": [s.name for s in scenarios], "knobs": [k.key for k in knobs], "sampler": sampler,
            "population": population, "generations": generations, "seed": seed, "objective": objective}


def tune(
    name: str,
    scenarios: Sequence[Scenario],
    validation: Scenario | None = None,
    *,
    population: int = 12,
    generations: int = 6,
    seed: int = 0,
    sampler: str = "cmaes",
    study: StudySpec | None = None,
    report: Callable[[str], None] = print,
    on_trial: Callable[[int, int, float | None], None] | None = None,
    objective: str = "mean",
) -> TuneResult:
    """Tune controller ``name`` (a config name or path) on ``scenarios`` in ``study``; validate on ``validation``.

    Reports a line per finished trial, and calls ``on_trial(finished, budget, best_J)`` (a progress bar) once
    the study is open (``finished``: by earlier runs) and after each trial.
    ``study`` default: in memory, on this process. ``objective``: ``mean`` (this module's J) or ``cvar``
    (``exort.research.robust``: the tail of issue 16's target margins against the shipped PD + g, with a TV
    and saturation budget).
    """
    from optuna.distributions import BaseDistribution, FloatDistribution

    from exort.research.study import open_search

    study = study or StudySpec()
    path = controller_config_path(name)
    cfg = read_yaml(path)
    params = dict(cfg.get("params", {}))
    knobs = search_space(params, str(cfg.get("type")))
    robot = load_robot()
    profiles = knob_profiles(robot, params, knobs)
    validation = validation or holdout_scenario(scenarios[0])
    cls = _objective_class(objective)
    report(f"{name}: {objective} objective, yardstick on {', '.join(s.name for s in scenarios)} and {validation.name}")
    train_ref = cls.reference(scenarios, robot)
    val_ref = cls.reference([validation], robot)
    obj = cls(str(path), params, knobs, list(scenarios), train_ref, profiles, robot)
    x0 = dict(zip((k.key for k in knobs), initial_point(params, knobs, profiles), strict=True))
    identity = _identity(path, scenarios, knobs, sampler, population, generations, seed, objective)
    distributions: dict[str, BaseDistribution] = {k.key: FloatDistribution(k.lo, k.hi, log=True) for k in knobs}
    search = open_search(
        study.storage, study.name or path.stem, identity, distributions, x0, sampler=sampler, seed=seed,
        population=population, generations=generations, resume=study.resume, join=study.join)
    t0 = time.perf_counter()
    report(f"{name}: {len(knobs)} knobs ({', '.join(k.key for k in knobs)}), {sampler}, 1 + {generations} × "
           f"{population} trials, study {search.study.study_name!r}, {len(search.finished())} finished before")

    finished = _trial_reporter(search, len(scenarios), report, on_trial)
    if on_trial is not None:
        best = search.best()
        on_trial(len(search.finished()), search.budget, best.value if best else None)
    with open_executor(study.executor) as mapper:
        search.run(obj, mapper, finished, take_over=study.resume)
    if study.join:
        search.wait_for_others(report)
    return _result(search, obj, validation, val_ref, sampler, objective, time.perf_counter() - t0)


def _trial_reporter(search: Any, steps: int, report: Callable[[str], None],
                    on_trial: Callable[[int, int, float | None], None] | None) -> Callable[[Any], None]:
    """What ``tune`` does as each trial ends: a line (its J or where it was pruned, the best so far), then
    ``on_trial(finished, budget, best_J)``."""
    from optuna.trial import TrialState

    from exort.research.study import generation_of

    def finished(trial: Any) -> None:
        best = search.best()
        what = (f"J = {trial.value:.4f}" if trial.state == TrialState.COMPLETE else
                f"pruned after {len(trial.intermediate_values)} of {steps} scenarios at J = {trial.value:.4f}")
        so_far = f"; best J = {best.value:.4f} (trial {best.number})" if best else ""
        report(f"  trial {trial.number} (generation {generation_of(trial.number, search.population)}/"
               f"{search.generations}): {what}{so_far}")
        if on_trial is not None:
            on_trial(len(search.finished()), search.budget, best.value if best else None)

    return finished


def _result(search: Any, obj: Objective, validation: Scenario, val_ref: list[dict[str, float]], sampler: str,
            objective: str, wall_s: float) -> TuneResult:
    """The study's best trial, validated on the held-out scenario beside the initial gains."""
    from optuna.trial import TrialState

    best = search.best()
    first = search.study.get_trials(deepcopy=False)[0]
    tuned = apply_knobs(obj.params, obj.knobs, [best.params[k.key] for k in obj.knobs], obj.profiles)
    finished = search.finished()
    return TuneResult(
        name=Path(obj.name).stem, params=tuned, initial_params=obj.params, train_score=float(best.value),
        initial_train_score=float(first.value), validation_score=obj.score(tuned, [validation], val_ref),
        initial_validation_score=obj.score(obj.params, [validation], val_ref), evaluations=len(finished),
        pruned=sum(t.state == TrialState.PRUNED for t in finished), wall_s=wall_s, knobs=obj.knobs,
        scenarios=[s.name for s in obj.scenarios], validation=validation.name, sampler=sampler,
        population=search.population, generations=search.generations, seed=search.seed, best_trial=best.number,
        objective=objective)


def best_so_far(name: str | Path, study: StudySpec) -> tuple[dict[str, Any], int, float] | None:
    """The best finished trial of ``study`` (in its storage) as ``(params, trial number, J)``; None if none."""
    import optuna
    from optuna.trial import TrialState

    if study.storage is None:
        return None
    path = controller_config_path(str(name))
    try:
        s = optuna.load_study(study_name=study.name or path.stem, storage=study.storage)
    except KeyError:  # interrupted before the study was created
        return None
    done = [t for t in s.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)) if t.value is not None]
    if not done:
        return None
    best = min(done, key=lambda t: (t.value, t.number))
    assert best.value is not None
    params = dict(read_yaml(path).get("params", {}))
    knobs = search_space(params, str(read_yaml(path).get("type")))
    tuned = apply_knobs(params, knobs, [best.params[k.key] for k in knobs], knob_profiles(load_robot(), params, knobs))
    return tuned, best.number, float(best.value)


def write_tuned_yaml(result: TuneResult, source: Path, out: Path) -> Path:
    """Write the tuned controller YAML: the source config with the tuned params and a provenance header."""
    return _write_params_yaml(source, result.params, out, [
        f"# Tuned by `exort tune` (exort.research.tuning): Optuna {result.sampler}, seed {result.seed}, population "
        f"{result.population}, {result.generations} generations, {result.evaluations} evaluations "
        f"({result.pruned} pruned); best trial {result.best_trial}.",
        f"# Objective J ({_OBJECTIVE_DOCS[result.objective]}) on {', '.join(result.scenarios)}: "
        f"{result.initial_train_score:.4g} (initial gains) -> {result.train_score:.4g}.",
        f"# Held-out {result.validation}: {result.initial_validation_score:.4g} -> {result.validation_score:.4g}.",
        f"# Knobs: {', '.join(k.key for k in result.knobs)}; all other params as in {source.name}.",
    ])


def write_checkpoint_yaml(source: Path, params: dict[str, Any], trial: int, score: float, out: Path) -> Path:
    """Write a search's best gains so far (``trial``'s, objective ``score``) as a loadable controller YAML,
    replaced atomically so that a crash never leaves half a file."""
    tmp = out.with_name(out.name + ".tmp")
    _write_params_yaml(source, params, tmp, [
        f"# Best so far of an unfinished `exort tune`: trial {trial}, objective J {score:.4g} on the training "
        "scenarios; not validated on the held-out scenario.",
    ])
    tmp.replace(out)
    return out


def _write_params_yaml(source: Path, params: dict[str, Any], out: Path, provenance: list[str]) -> Path:
    """The source config with ``params``, its own comments (less an earlier tuning's) and ``provenance``."""
    cfg = read_yaml(source)
    cfg["params"] = params
    comments = [line for line in source.read_text().splitlines() if line.startswith("#")]
    header = [*(c for c in comments if not c.startswith(_PROVENANCE)), *provenance]
    out.parent.mkdir(parents=True, exist_ok=True)
    body = yaml.safe_dump(cfg, sort_keys=False, allow_unicode=True, default_flow_style=None)
    out.write_text("\n".join(header) + "\n" + body)
    return out


#: the comment lines ``exort tune`` writes (replaced, not accumulated, when a tuned file is tuned again)
#: where each objective is defined, for the tuned file's header
_OBJECTIVE_DOCS = {"mean": "exort.research.tuning docstring", "cvar": "CVaR of target margins, exort.research.robust"}
_PROVENANCE = ("# Tuned by", "# Objective J", "# Held-out", "# Knobs:", "# Best so far")
