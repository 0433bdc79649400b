"""exort tune (search space, knob mapping, a tiny run writing a loadable YAML) and exort sweep."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exort.config import read_yaml
from exort.controllers import controller_config_path, controller_names, make_controller
from exort.controllers.sliding_mode import disturbance_limit
from exort.model import RobotModel
from exort.research.knobs import apply_knobs, initial_point, joint_profiles, knob_profiles, search_space
from exort.research.scenario import load_scenario
from exort.research.sweep import draw_samples, run_sweep, summarise, write_outputs
from exort.research.tuning import holdout_scenario, tune, write_tuned_yaml


def test_every_shipped_controller_has_a_search_space_over_real_keys(robot: RobotModel) -> None:
    model = joint_profiles(robot)
    assert model["accel"][0] == 1.0 and model["torque"][0] == 1.0
    for name in controller_names():
        cfg = read_yaml(controller_config_path(name))
        params = dict(cfg["params"])
        knobs = search_space(params, cfg["type"])
        profiles = knob_profiles(robot, params, knobs)
        x = [np.sqrt(k.lo * k.hi) for k in knobs]
        tuned = apply_knobs(params, knobs, x, profiles)
        make_controller(name, robot, tuned)  # every knob maps onto a key the controller accepts
        for knob, value in zip(knobs, x, strict=True):
            if knob.key == "elm.max_ratio":
                assert np.allclose(np.asarray(tuned["elm"]["k1_max"]) / np.asarray(tuned["k1"]), value, rtol=1e-3)
                continue
            if knob.key == "elm.disturbance_share":
                limit = disturbance_limit(tuned["reach_pole"])
                assert tuned["elm"]["disturbance_rate"] == pytest.approx(value * limit, rel=1e-3)
                continue
            got = tuned["elm"][knob.key[4:]] if knob.key.startswith("elm.") else tuned[knob.key]
            expect = value * (profiles[knob.key] if knob.profile else 1.0)
            assert np.allclose(got, expect, rtol=1e-3)
        # the inverse map recovers the searched values (first joint for per-joint gains)
        assert np.allclose(initial_point(tuned, knobs, profiles), x, rtol=1e-3)


def test_every_corner_of_each_search_space_is_a_config_the_controller_accepts(robot: RobotModel) -> None:
    """A trial may sit on any knob's bound (CMA-ES clips to them): all knobs at their lower bounds, all at their
    upper bounds and each one alone at either, from each shipped config, build a controller."""
    for name in controller_names():
        cfg = read_yaml(controller_config_path(name))
        params = dict(cfg["params"])
        knobs = search_space(params, cfg["type"])
        profiles = knob_profiles(robot, params, knobs)
        start = initial_point(params, knobs, profiles)
        corners = [[k.lo for k in knobs], [k.hi for k in knobs]]
        for i, knob in enumerate(knobs):
            corners += [[*start[:i], end, *start[i + 1:]] for end in (knob.lo, knob.hi)]
        for x in corners:
            make_controller(name, robot, apply_knobs(params, knobs, x, profiles))


def test_the_first_trial_is_the_shipped_config(robot: RobotModel) -> None:
    """The search starts from each shipped config exactly: its per-joint shape is kept, only scaled."""
    for name in controller_names():
        cfg = read_yaml(controller_config_path(name))
        params = dict(cfg["params"])
        knobs = search_space(params, cfg["type"])
        first = apply_knobs(params, knobs, initial_point(params, knobs, knob_profiles(robot, params, knobs)),
                            knob_profiles(robot, params, knobs))
        for knob in knobs:
            if knob.key in ("elm.max_ratio", "elm.disturbance_share"):  # they set other keys, compared below
                continue
            key = knob.key[4:] if knob.key.startswith("elm.") else knob.key
            got, shipped = (first["elm"] if knob.key.startswith("elm.") else first)[key], (
                params["elm"] if knob.key.startswith("elm.") else params)[key]
            assert np.allclose(got, shipped, rtol=1e-3), (name, knob.key, got, shipped)
        if "elm" in params:
            for key in ("k1_max", "k2_max", "disturbance_rate"):
                if key in params["elm"]:
                    assert np.allclose(first["elm"][key], params["elm"][key], rtol=1e-3), (name, key)


def test_holdout_differs_from_its_base() -> None:
    base = load_scenario("paper_s2")
    h = holdout_scenario(base)
    assert h.name != base.name
    assert h.reference_wave.omega != base.reference_wave.omega
    assert (h.mass_scale, h.payload, h.noise_dq) != (base.mass_scale, base.payload, base.noise_dq)


def test_a_tiny_tuning_run_writes_a_loadable_config(robot: RobotModel, tmp_path: Path) -> None:
    train = load_scenario("paper_s1").replace(duration=0.3)
    lines: list[str] = []
    result = tune("dsmc", [train], holdout_scenario(train), population=5, generations=1, seed=1,
                  report=lines.append)
    assert result.evaluations == 1 + 5 and np.isfinite(result.train_score) and np.isfinite(result.validation_score)
    assert result.train_score <= result.initial_train_score  # trial 0 is the config's own gains
    assert any("trial 5 (generation 1/1)" in line for line in lines)  # progress is reported
    out = write_tuned_yaml(result, controller_config_path("dsmc"), tmp_path / "dsmc_tuned.yaml")
    text = out.read_text()
    assert "Optuna cmaes" in text and "Held-out" in text
    ctl = make_controller(out, robot)
    assert np.allclose(ctl.k1, result.params["k1"])  # type: ignore[attr-defined]
    # only the knobs changed
    original = read_yaml(controller_config_path("dsmc"))["params"]
    assert {k for k in original if original[k] != result.params[k]} <= {"k1", "k2", "reach_pole"}


@pytest.mark.parametrize("sampler", ["cmaes", "tpe", "de"])
def test_tuning_is_deterministic_for_a_seed(sampler: str, tmp_path: Path) -> None:
    """The same seed gives the same search, trial for trial; another seed another one."""
    import optuna

    from exort.research.tuning import StudySpec

    train = load_scenario("paper_s1").replace(duration=0.2)
    runs, studies = [], []
    for i, seed in enumerate((3, 3, 4)):
        url = f"sqlite:///{tmp_path}/{i}.db"
        runs.append(tune("dtsmc_exp", [train], train, population=4, generations=2, seed=seed, sampler=sampler,
                         study=StudySpec(url), report=lambda _line: None))
        studies.append([(t.params, t.value) for t in optuna.load_study(study_name="dtsmc_exp", storage=url).trials])
    assert runs[0].params == runs[1].params and runs[0].train_score == runs[1].train_score
    assert runs[0].best_trial == runs[1].best_trial and runs[0].evaluations == runs[1].evaluations == 9
    assert studies[0] == studies[1] and studies[2][1:] != studies[0][1:]


def test_samples_are_seeded_and_inside_their_ranges() -> None:
    a, b = draw_samples(50, 4), draw_samples(50, 4)
    assert a == b and a != draw_samples(50, 5)
    for s in a:
        assert 0.8 <= s.length_scale <= 1.2 and 0.7 <= s.mass_scale <= 1.3
        assert 0.0 <= s.payload <= 1.0 and 0.0 <= s.disturbance_scale <= 2.0
    assert 0 < sum(s.noise for s in a) < 50


@pytest.mark.parametrize("workers", [1, 2])
def test_sweep_runs_in_parallel_and_writes_table_and_boxplot(workers: int, tmp_path: Path) -> None:
    sc = load_scenario("paper_s2").replace(duration=0.3)
    samples = draw_samples(2, 0)
    names = ["pd_gravity", "dsmc"]
    runs = run_sweep(sc, names, samples, workers=workers)
    assert [(r.controller, r.sample) for r in runs] == [(c, s.index) for c in names for s in samples]
    summaries = summarise(runs, names)
    assert [s.runs for s in summaries] == [2, 2]
    paths = write_outputs(runs, summaries, samples, tmp_path, "test")
    assert all(p.is_file() and p.stat().st_size > 0 for p in paths)
    assert (tmp_path / "boxplot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if workers == 2:  # the same samples give the same numbers in parallel and serially
        serial = run_sweep(sc, names, samples, workers=1)
        assert [(r.ise, r.ce) for r in serial] == [(r.ise, r.ce) for r in runs]


def test_an_interrupted_sweep_keeps_its_runs_and_resumes_to_the_same_result(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """Ctrl-C in the third of four runs: exit 130, the two finished runs journalled; ``--resume`` runs only
    the two missing ones (a last line cut short by a crash is dropped), and the result is the same as an
    uninterrupted sweep's. A journal of another sweep is refused, naming what differs."""
    import exort.research.sweep
    from exort.cli import main
    from exort.paths import CONFIG_DIR

    scenario = tmp_path / "short.yaml"
    scenario.write_text((CONFIG_DIR / "scenarios" / "paper_s2.yaml").read_text().replace("duration: 20.0",
                                                                                          "duration: 0.3"))
    base = ["sweep", str(scenario), "--controllers", "pd_gravity,dsmc", "--samples", "2", "--workers", "1"]
    assert main([*base, "--out", str(tmp_path / "full")]) == 0
    inner, calls = exort.research.sweep._run_one, []

    def interrupted(task: Any) -> Any:
        calls.append(task)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return inner(task)

    monkeypatch.setattr(exort.research.sweep, "_run_one", interrupted)
    part = tmp_path / "part"
    assert main([*base, "--out", str(part)]) == 130
    journal = (part / "runs.jsonl").read_text().splitlines()
    assert len(journal) == 1 + 2 and not (part / "runs.csv").exists()
    (part / "runs.jsonl").write_text("\n".join(journal) + '\n{"controller": "ds')  # a crash mid-line
    calls.clear()
    monkeypatch.setattr(exort.research.sweep, "_run_one", lambda task: calls.append(task) or inner(task))
    assert main([*base, "--out", str(part), "--resume"]) == 0
    assert len(calls) == 2
    assert (part / "runs.csv").read_text() == (tmp_path / "full" / "runs.csv").read_text()
    assert len((part / "runs.jsonl").read_text().splitlines()) == 1 + 4
    capsys.readouterr()
    assert main([*base[:-4], "--samples", "3", "--workers", "1", "--out", str(part), "--resume"]) == 2
    assert "journal of another sweep: samples was 2, now 3" in capsys.readouterr().err
    assert main([*base, "--out", str(tmp_path / "none"), "--resume"]) == 2
    assert "no journal to resume" in capsys.readouterr().err


def test_the_sweep_journal_is_valid_json_lines_with_null_and_a_reason(tmp_path: Path) -> None:
    """A diverged run's ISE and CE are not numbers: the journal writes null and why (strict JSON, no NaN), and
    a resumed journal reads back the same runs, failures included."""
    from exort.research.sweep import Journal, Run

    def strict(line: str) -> dict[str, Any]:
        def refuse(word: str) -> None:
            raise ValueError(f"{word} is not JSON")

        return dict(json.loads(line, parse_constant=refuse))

    header = {"exort_sweep": 2, "seed": 0}
    runs = [Run("dsmc", 0, math.nan, math.nan, True, "diverged: a non-finite state or torque"),
            Run("pd_gravity", 0, 0.25, 1.5e3, False, None),
            Run("smc", 1, 3.0, 2e3, False, "peak |e| 0.8 rad after 5 s is over 0.5 rad")]
    journal = Journal(tmp_path / "runs.jsonl", header)
    journal.open(runs)
    journal.close()
    lines = [strict(line) for line in (tmp_path / "runs.jsonl").read_text().splitlines()]
    assert lines[0] == header
    assert lines[1]["ise"] is None and lines[1]["ce"] is None and "diverged" in lines[1]["null_reason"]
    assert lines[1]["failed"] is True and lines[2]["failed"] is False and "null_reason" not in lines[2]
    back = Journal(tmp_path / "runs.jsonl", header).resume()
    assert [(r.controller, r.sample, r.diverged, r.failure) for r in back] == [
        (r.controller, r.sample, r.diverged, r.failure) for r in runs]
    assert math.isnan(back[0].ise) and (back[1].ise, back[1].ce) == (0.25, 1.5e3)
    assert summarise(back, ["dsmc", "pd_gravity", "smc"])[2].failed == 1
