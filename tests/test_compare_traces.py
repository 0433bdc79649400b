"""``exort compare``'s honest columns and ``--traces``: every index in the JSON is recomputed, independently of
``exort.research.metrics``, from the Parquet trace alone (its samples and its schema metadata)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from exort.model import RobotModel
from exort.research.compare import run_comparison, write_outputs, write_traces
from exort.research.metrics import FAIL_RAD, RECOVERY_RAD, SAT_RTOL, TRANSIENT_S
from exort.research.scenario import load_scenario
from exort.research.traces import read_trace

ROWS = ("pd_gravity", "adtsmc_exp")


@pytest.fixture(scope="module")
def outputs(robot: RobotModel, tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, object], Path, Path]:
    """A 5.5 s scenario 2 (its large initial error, then the disturbance from 5 s) with a 2 N·m step load on the
    elbow at 5.2 s, and two rows."""
    scenario = load_scenario("paper_s2").replace(duration=5.5, step_torque=np.array([0.0, 0.0, 0.0, 2.0, 0.0]),
                                                 step_start=np.array([0.0, 0.0, 0.0, 5.2, 0.0]))
    cmp = run_comparison(scenario, list(ROWS), robot, progress=False)
    out = tmp_path_factory.mktemp("compare")
    write_outputs(cmp, None, out / "s.json")
    write_traces(cmp, out / "traces", robot)
    return json.loads((out / "s.json").read_text()), out / "traces" / scenario.name, out


def _trapezoid(t: np.ndarray, y: np.ndarray) -> float:
    return float(np.sum((y[1:] + y[:-1]) * np.diff(t)) / 2)


@pytest.mark.parametrize("name", ROWS)
def test_the_json_indices_are_recomputed_from_the_trace(name: str, outputs: tuple[dict, Path, Path]) -> None:
    data, folder, _ = outputs
    row = data["controllers"][name]
    x, meta = read_trace(folder / f"{name}.parquet")
    t, e, u = x["t"], x["q"] - x["q_d"], x["tau"]
    sq = (e**2).sum(axis=1)
    late = t >= TRANSIENT_S
    rate = np.abs(np.diff(u, axis=0)) / np.diff(t)[:, None]
    on_limit = (np.abs(u) >= (1 - SAT_RTOL) * np.array(meta["torque_peak"])).any(axis=1)
    on_limit[1:] |= (rate >= (1 - SAT_RTOL) * np.array(meta["torque_rate_limit"])).any(axis=1)
    quarter = t >= t[-1] - (t[-1] - t[0]) / 4
    recomputed = {
        "ISE": _trapezoid(t, sq), "ITSE": _trapezoid(t, t * sq), "CE": _trapezoid(t, (u**2).sum(axis=1)),
        "TV": np.abs(np.diff(u, axis=0)).sum() / (t[-1] - t[0]), "PEAK_E5": np.abs(e[late]).max(),
        "ISE_5": _trapezoid(t[late], sq[late]), "RMS_Q4": math.sqrt(sq[quarter].mean()),
        "SATURATED": on_limit.mean(),
    }
    for key, value in recomputed.items():
        assert row[key] == pytest.approx(value, rel=1e-9, abs=1e-15), key
    assert row["failed"] is (row["PEAK_E5"] > FAIL_RAD) and row["diverged"] is meta["diverged"] is False
    assert meta["controller"] == name and "type:" in meta["controller_config"]
    assert meta["step_torque"][3] == 2.0 and meta["step_start"][3] == 5.2
    if row["RECOVERY"] is None:  # still outside 5 mrad at the end, 0.3 s after the step: said so
        assert np.abs(e[-1]).max() > RECOVERY_RAD and "not back within" in row["null_reasons"]["RECOVERY"]


def test_the_trace_has_the_surfaces_and_gains_with_units(outputs: tuple[dict, Path, Path]) -> None:
    import pyarrow.parquet as pq

    _, folder, _ = outputs
    schema = pq.read_schema(folder / "adtsmc_exp.parquet")
    names = set(schema.names)
    for channel in ("q", "q_d", "tau", "s", "sigma", "K1", "K2"):
        assert f"{channel}.forearm_pronation" in names, channel
    units = {f.name: f.metadata[b"unit"].decode() for f in schema}
    assert units["t"] == "s" and units["q.elbow_flexion"] == "rad" and units["tau.elbow_flexion"] == "N*m"
    assert units["sigma.elbow_flexion"] == "rad/s^2"
    x, _ = read_trace(folder / "adtsmc_exp.parquet")
    assert x["q"].shape == (x["t"].size, 5) and np.all(np.diff(x["t"]) > 0)


def test_exort_compare_traces_a_short_run_and_says_why_its_late_indices_are_null(tmp_path: Path) -> None:
    """Through the CLI: ``--traces`` writes the row's Parquet; a 0.3 s run has no 'after 5 s' indices, so they
    are null with the reason, and it is not failed."""
    from exort.cli import main
    from exort.paths import CONFIG_DIR

    short = tmp_path / "short.yaml"
    text = (CONFIG_DIR / "scenarios" / "paper_s1.yaml").read_text()
    short.write_text(text.replace("duration: 20.0", "duration: 0.3"))
    argv = ["compare", str(short), "--controllers", "pd_gravity", "--out", str(tmp_path / "out"),
            "--json", str(tmp_path / "s.json"), "--traces", str(tmp_path / "traces")]
    assert main(argv) == 0
    row = json.loads((tmp_path / "s.json").read_text())["controllers"]["pd_gravity"]
    assert row["PEAK_E5"] is None and row["ISE_5"] is None and row["failed"] is False
    assert row["null_reasons"]["ISE_5"] == f"the run ends before {TRANSIENT_S:g} s"
    assert row["null_reasons"]["RECOVERY"] == "the scenario has no step loads"
    x, _ = read_trace(tmp_path / "traces" / "paper_s1" / "pd_gravity.parquet")
    assert x["t"].size == 301 and x["t"][-1] == pytest.approx(0.3)
    header = (tmp_path / "out" / "table.csv").read_text().splitlines()[0]
    assert header.endswith("SATURATED,RECOVERY,F*,X,failed,diverged,failure")
