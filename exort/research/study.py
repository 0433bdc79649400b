"""The Optuna study behind ``exort tune``: RDB storage, samplers, pruning, and a search that resumes.

A study is a fixed sequence of trials in generations: trial 0 is the current config's gains, then
``generations`` generations of ``population`` trials. A generation's trials are all asked (their
parameters stored) before any of them runs, by a sampler made afresh for each trial from the seed and the
trial's number, so each trial's parameters depend only on the finished trials of earlier generations, in
order. Its trials then run in parallel (``exort.research.executors``) and each is stored as it ends. A
trial is pruned when its running objective after a scenario is worse than the median of the earlier
generations' at that step (Optuna's ``MedianPruner`` on a study of those trials only), so pruning does
not depend on which trial of its own generation finished first either.

Hence one seed gives one sequence of trials, whether it ran in one go or was killed and resumed: after a
crash or Ctrl-C the study holds every finished trial and, RUNNING, the asked ones that had not finished;
``resume`` runs those with their stored parameters, asks the rest of their generation, and goes on.
``join`` instead adds this process as one more worker of a study on a shared server (PostgreSQL), whose
trials then depend on the timing of the workers. Samplers: ``cmaes`` (Optuna's CMA-ES), ``tpe`` and
``de`` (differential evolution whose slots are the generations' trials: ``exort.research.de``).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.distributions import BaseDistribution
from optuna.trial import FrozenTrial, TrialState

from exort.research.de import DESampler, generation_end, generation_of
from exort.research.executors import Mapper
from hal.errors import ConfigError

SAMPLERS = ("cmaes", "tpe", "de")
FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)

optuna.logging.set_verbosity(optuna.logging.WARNING)


def storage_url(text: str | None, default_db: Path) -> str:
    """``--storage``: a SQLAlchemy URL (``postgresql://...``, ``sqlite:///...``) or, by default, SQLite in
    ``default_db``."""
    if text is None:
        default_db.parent.mkdir(parents=True, exist_ok=True)
        return f"sqlite:///{default_db}"
    if "://" not in text:
        raise ConfigError(f"--storage {text!r}: not a database URL (sqlite:///FILE or postgresql://USER@HOST/DB)")
    if text.startswith("postgresql://"):  # the driver exort installs, whichever SQLAlchemy's default is
        return "postgresql+psycopg://" + text.removeprefix("postgresql://")
    return text


def open_storage(url: str) -> optuna.storages.BaseStorage:
    """The study database at ``url``; a missing driver or a server that does not answer is one line."""
    try:
        return optuna.storages.RDBStorage(url)
    except ImportError:  # the dialect's driver module (Optuna re-raises SQLAlchemy's as its own)
        raise ConfigError(f"--storage {url}: its database driver is not installed"
                          + (": pip install 'exort[postgres]'" if url.startswith("postgresql") else "")) from None
    except Exception as exc:  # SQLAlchemy's OperationalError and kin: the server, its address or its auth
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"--storage {url}: cannot open the study database: {first}") from None


def make_sampler(kind: str, seed: int, number: int, population: int) -> optuna.samplers.BaseSampler:
    """The sampler that asks trial ``number``: made afresh and seeded by ``(seed, number)`` (module docstring).
    CMA-ES starts at the centre of the (log) box, the same for every controller; it and DE rank a pruned
    trial by its running J."""
    s = int(np.random.SeedSequence([seed, number]).generate_state(1)[0])
    if kind == "cmaes":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # consider_pruned_trials
            return optuna.samplers.CmaEsSampler(seed=s, popsize=population, n_startup_trials=1,
                                                consider_pruned_trials=True, warn_independent_sampling=False)
    if kind == "tpe":
        return optuna.samplers.TPESampler(seed=s, n_startup_trials=population + 1, multivariate=True)
    if kind == "de":
        return DESampler(population, seed=s)
    raise ConfigError(f"--sampler {kind!r}: not one of {', '.join(SAMPLERS)}")


@dataclass
class Task:
    """One trial to run in a worker: its parameters, the earlier generations' trials (for pruning), the
    objective (``partials(params)`` yields each scenario's J) and the pruner."""

    number: int
    params: dict[str, float]
    history: list[FrozenTrial]
    objective: Any
    pruner: optuna.pruners.BasePruner


@dataclass
class Outcome:
    """A finished trial: the running objective after each scenario, and the value (None if pruned)."""

    number: int
    intermediate: list[float]
    value: float | None


def run_trial(task: Task) -> Outcome:
    """Score ``task.params`` scenario by scenario, pruned against ``task.history`` (a worker's function)."""
    view = optuna.create_study(direction="minimize", pruner=task.pruner, sampler=optuna.samplers.RandomSampler(0))
    view.add_trials(task.history)
    probe = view.ask()
    steps = len(task.objective.scenarios)
    running: list[float] = []
    for step, value in enumerate(task.objective.running(task.params)):
        running.append(value)
        probe.report(value, step)
        if step + 1 < steps and probe.should_prune():
            return Outcome(task.number, running, None)
    return Outcome(task.number, running, running[-1])


@dataclass
class Search:
    """A study (in ``storage``), its trials' distributions, and how they are asked (module docstring)."""

    study: optuna.Study
    storage: optuna.storages.BaseStorage
    distributions: dict[str, BaseDistribution]
    sampler: str
    seed: int
    population: int
    generations: int

    @property
    def budget(self) -> int:
        return generation_end(self.generations, self.population)

    def finished(self) -> list[FrozenTrial]:
        return self.study.get_trials(deepcopy=False, states=FINISHED)

    def best(self) -> FrozenTrial | None:
        done = self.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        return min(done, key=lambda t: (t.value, t.number)) if done else None

    def asked(self) -> int:
        """The number of trials asked (all but the WAITING one the study was created with)."""
        return len(self.study.get_trials(deepcopy=False, states=(*FINISHED, TrialState.RUNNING, TrialState.FAIL)))

    def _ask(self, until: int) -> list[FrozenTrial]:
        """Ask trials until ``until`` are asked (each with its own fresh sampler)."""
        asked = []
        while (n := self.asked()) < until:
            self.study.sampler = make_sampler(self.sampler, self.seed, n, self.population)
            trial = self.study.ask(self.distributions)
            asked.append(self.study.get_trials(deepcopy=False)[trial.number])
        return asked

    def _tell(self, out: Outcome) -> FrozenTrial:
        study_id = self.storage.get_study_id_from_name(self.study.study_name)
        tid = self.storage.get_trial_id_from_study_id_trial_number(study_id, out.number)
        for step, v in enumerate(out.intermediate):
            self.storage.set_trial_intermediate_value(tid, step, v)
        if out.value is None:
            return self.study.tell(out.number, state=TrialState.PRUNED)
        return self.study.tell(out.number, out.value)

    def run(self, objective: Any, mapper: Mapper, on_trial: Callable[[FrozenTrial], None], *, take_over: bool) -> None:
        """Ask and run generations (on ``mapper``, an open executor) until the budget is spent; ``take_over``:
        first run the RUNNING trials a stopped process left (``resume``), completing their generation."""
        todo = list(self.study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))) if take_over else []
        pruner = optuna.pruners.MedianPruner(n_startup_trials=self.population)
        while True:
            n = self.asked()
            gen = generation_of(max(n - 1, 0), self.population) if todo else generation_of(n, self.population)
            if gen > self.generations:
                break
            todo += self._ask(min(generation_end(gen, self.population), self.budget))
            if not todo:
                break
            start = generation_end(gen - 1, self.population) if gen > 0 else 0
            history = [t for t in self.finished() if t.number < start]
            tasks = [Task(t.number, dict(t.params), history, objective, pruner) for t in todo]
            for _, outcome in mapper(run_trial, tasks):
                on_trial(self._tell(outcome))
            todo = []

    def wait_for_others(self, report: Callable[[str], None], poll_s: float = 1.0) -> None:
        """Return once no trial is RUNNING: the other workers' last trials (``join``); polls the storage,
        which has no notification. A worker that crashed leaves its trial RUNNING: Ctrl-C, then ``resume``."""
        said = ""
        while running := self.study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            numbers = ", ".join(str(t.number) for t in running)
            if numbers != said:
                report(f"waiting for other workers' trials: {numbers}")
                said = numbers
            time.sleep(poll_s)


def open_search(storage: str | None, name: str, identity: dict[str, Any], distributions: dict[str, BaseDistribution],
                x0: dict[str, float], *, sampler: str, seed: int, population: int, generations: int,
                resume: bool = False, join: bool = False) -> Search:
    """Create study ``name`` in ``storage`` (a URL; None: in memory) with trial 0 at ``x0``, or with
    ``resume``/``join`` continue it (created if missing when joining).

    Raises:
        ConfigError: naming the storage and study when it exists and neither flag is given, is missing on
            ``resume``, or was made with other settings (naming the first that differs).
    """
    where = storage or "memory"
    rdb = optuna.storages.InMemoryStorage() if storage is None else open_storage(storage)
    try:
        study = optuna.create_study(storage=rdb, study_name=name, direction="minimize")
    except optuna.exceptions.DuplicatedStudyError:
        if not (resume or join):
            raise ConfigError(f"{where}: study {name!r} exists: --resume continues it, --join adds a worker to it, "
                              "or choose another --study") from None
        study = optuna.load_study(study_name=name, storage=rdb)
        for key, value in identity.items():
            if study.user_attrs.get(key) != value:
                raise ConfigError(f"{where}: study {name!r} is another search: {key} was "
                                  f"{study.user_attrs.get(key)!r}, now {value!r}") from None
    else:
        if resume:
            optuna.delete_study(study_name=name, storage=rdb)
            raise ConfigError(f"{where}: no study {name!r} to resume (run without --resume)")
        for key, value in identity.items():
            study.set_user_attr(key, value)
        study.enqueue_trial(x0)
    return Search(study, rdb, distributions, sampler, seed, population, generations)
