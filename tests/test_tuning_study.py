"""exort tune on Optuna: the stored study, pruning, refusals, and a run killed at a random moment and resumed
ending with the same trials, best trial included, as a run never killed."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import optuna
import pytest
from test_record_signals import wait_until
from tune_rig import BUDGET, POPULATION, short_scenarios, tune_args

from exort.cli import main
from exort.research.study import generation_of


def trials(db: Path) -> list[tuple[Any, ...]]:
    """What two runs of one seed must share: every trial's number, state, value, params and steps."""
    study = optuna.load_study(study_name="dsmc", storage=f"sqlite:///{db}")
    return [(t.number, t.state.name, t.value, t.params, t.intermediate_values)
            for t in sorted(study.get_trials(), key=lambda t: t.number)]


Reference = tuple[list[str], list[tuple[Any, ...]], Path]


@pytest.fixture(scope="module")
def references(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Reference]:
    """A run never stopped with a given ``--sampler`` (made once each): its scenarios, trials and tuned YAML."""
    made: dict[str, Reference] = {}

    def reference(sampler: str) -> Reference:
        if sampler not in made:
            folder = tmp_path_factory.mktemp(f"reference-{sampler}")
            scenarios = short_scenarios(folder)
            assert main(tune_args(scenarios, folder / "dsmc.yaml", "--sampler", sampler)) == 0
            made[sampler] = scenarios, trials(folder / "dsmc.db"), folder / "dsmc.yaml"
        return made[sampler]

    return reference


@pytest.fixture
def reference(references: Callable[[str], Reference]) -> Reference:
    """The default sampler's (CMA-ES) run never stopped."""
    return references("cmaes")


def test_every_trial_is_stored_and_hopeless_ones_are_pruned(reference: Reference) -> None:
    """The budget is trial 0 (the config's gains) and 2 generations of 5; pruning starts once a whole
    generation is behind, against the earlier generations' median after the first scenario."""
    _, done, out = reference
    assert [t[0] for t in done] == list(range(BUDGET))
    assert {t[1] for t in done} == {"COMPLETE", "PRUNED"}  # for this seed, some are pruned
    assert done[0][1] == "COMPLETE" and len(done[0][4]) == 2
    for number, state, value, _params, steps in done:
        if state == "PRUNED":
            assert generation_of(number, POPULATION) == 2 and list(steps) == [0]
            earlier = sorted(t[4][0] for t in done if t[1] == "COMPLETE" and generation_of(t[0], POPULATION) < 2)
            median = (earlier[(len(earlier) - 1) // 2] + earlier[len(earlier) // 2]) / 2
            assert value == steps[0] > median
    best = min((t for t in done if t[1] == "COMPLETE"), key=lambda t: t[2])
    assert f"best trial {best[0]}." in out.read_text()


@pytest.mark.parametrize("sampler", ["cmaes", "de"])
def test_a_run_killed_at_a_random_moment_and_resumed_has_the_same_trials(
        sampler: str, references: Callable[[str], Reference], tmp_path: Path) -> None:
    """SIGKILL to the whole process group (pool included) once a random number of trials have finished,
    then ``--resume`` in this process: every trial, and so the best one, is the never-killed run's."""
    scenarios, expected, _ = references(sampler)
    k = random.SystemRandom().randrange(1, BUDGET)
    out = tmp_path / "dsmc.yaml"
    args = tune_args(scenarios, out, "--sampler", sampler)
    proc = subprocess.Popen([sys.executable, "-m", "exort", *args], stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    assert proc.stderr is not None
    seen = 0
    for line in proc.stderr:
        seen += line.startswith("  trial ")
        if seen == k:
            break
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    # the pool's workers are reaped by init, not here: until they are, their rings' segments are not stale
    wait_until(lambda: not group_exists(proc.pid), "the killed pool's workers are reaped")
    assert seen == k, f"the tune ended before {k} trials"
    stored = trials(tmp_path / "dsmc.db")
    assert sum(t[1] in ("COMPLETE", "PRUNED") for t in stored) >= k
    assert main([*args, "--resume"]) == 0, f"killed after {k} trials"
    assert trials(tmp_path / "dsmc.db") == expected, f"killed after {k} trials"


def group_exists(pgid: int) -> bool:
    """Whether any process (a zombie included) is still in the process group ``pgid``."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _default_sigint() -> None:
    """In the child: Ctrl-C as in a terminal, even when this suite runs in the background (SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_keeps_the_best_gains_so_far_and_resume_continues(
        reference: Reference, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    """SIGINT after the first trial: exit 130, the best gains so far in a loadable YAML; --resume finishes
    the same study; a study of other settings or none at all is refused, naming what differs."""
    scenarios, expected, _ = reference
    out = tmp_path / "dsmc.yaml"
    proc = subprocess.Popen([sys.executable, "-m", "exort", *tune_args(scenarios, out)], stderr=subprocess.PIPE,
                            text=True, preexec_fn=_default_sigint)
    assert proc.stderr is not None
    for line in proc.stderr:
        if line.startswith("  trial "):
            break
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait() == 130, rest
    best = tmp_path / "dsmc.best-so-far.yaml"
    assert f"the best gains so far in {best}" in rest and "Best so far" in best.read_text()
    assert main(tune_args(scenarios, out)) == 2
    assert "study 'dsmc' exists: --resume continues it" in capsys.readouterr().err
    assert main([*tune_args(scenarios, out, "--resume"), "--seed", "2"]) == 2
    assert "study 'dsmc' is another search: seed was 1, now 2" in capsys.readouterr().err
    assert main(tune_args(scenarios, tmp_path / "none.yaml", "--resume")) == 2
    assert "no study 'dsmc' to resume" in capsys.readouterr().err
    assert main(tune_args(scenarios, out, "--resume")) == 0
    assert trials(tmp_path / "dsmc.db") == expected and not best.exists()


@pytest.mark.parametrize(("url", "says"), [
    ("postgresql://nobody@127.0.0.1:1/none", "cannot open the study database"),
    ("mysql://nobody@127.0.0.1:1/none", "its database driver"),
    ("no-url", "not a database URL"),
])
def test_a_storage_that_cannot_open_is_one_line(url: str, says: str, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    scenarios = short_scenarios(tmp_path)
    assert main(tune_args(scenarios, tmp_path / "dsmc.yaml", "--storage", url)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0] and "Traceback" not in err[0], err
