"""The interaction report of a session record (per exercise and repetition: mode, assistance share,
active range, peak interaction torque, gain), the same figures on the one-page report of a session with
an interactive mode, and ``exort report --patient``'s trend across records."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_interaction_session import _exercise, _files

from exort.records.interaction_report import INTERACTION_PNG, patient_trend, repetition_rows, write_interaction
from exort.records.replay import read_recorded_session
from exort.records.report import build_report, draw
from exort.telemetry.ring import ACTIONS
from hal.errors import ConfigError


@pytest.fixture(scope="module")
def records(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("runs")
    session, patient = _files(root, [_exercise("passive"), _exercise({"name": "active_assisted", "tunnel": 3}, 2)],
                              {"strength": 0.5, "seed": 4})
    for name in ("first", "second"):
        subprocess.run([sys.executable, "-m", "exort", "run", "--fast", "--quiet", "--socket", "off", "--rerun", "off",
                        "--session", str(session), "--patient", str(patient), "--out", str(root / name)],
                       check=True, capture_output=True)
    return root


def test_each_repetition_has_its_mode_and_figures_from_the_record(records: Path) -> None:
    rec = read_recorded_session(records / "first")
    rows = repetition_rows(rec)
    assert [(r["exercise"], r["repetition"], r["mode"]) for r in rows] == [
        (0, 0, "passive"), (1, 0, "active_assisted"), (1, 1, "active_assisted")]
    col = rec.layout.columns(rec.rows)
    for r in rows:
        m = ((col["exercise"][:, 0] == r["exercise"]) & (col["repetition"][:, 0] == r["repetition"])
             & (col["action"][:, 0] == ACTIONS.index("control")))  # the repetition's controlled cycles
        peak = np.nanmax(np.abs(col["tau_int"][m]), axis=0)
        assert list(r["peak_interaction_nm"].values()) == pytest.approx(peak.tolist(), rel=1e-12)
        assert peak.max() > 0.0  # the patient did push
        assert r["active_rom_deg"]["elbow_flexion"] > 60.0  # the 20° -> 90° move
    assert rows[0]["assistance_pct"] is None and rows[0]["gain"] is None  # passive: no share, no gain
    for r in rows[1:]:
        assert 0.0 <= r["assistance_pct"] <= 100.0
        assert r["gain"] is not None
    gains = rec.summary["interaction"][1]["gains"]
    assert len(gains) == 3  # the gain at the start of each repetition, then the one after the last
    assert [rows[1]["gain"]["elbow_flexion"], rows[2]["gain"]["elbow_flexion"]] == [g[3] for g in gains[:2]]
    assert rows[1]["gain_after"] == rows[2]["gain"] and rows[2]["gain_after"]["elbow_flexion"] == gains[2][3]
    assert gains[2] != gains[1]  # the last repetition adapted it too
    assert rows[0]["gain_after"] is None


def test_the_patient_trend_lists_every_record_in_start_order(records: Path) -> None:
    trend = patient_trend(records, "p")
    assert [t["folder"] for t in trend] == [str(records / f) for f in ("first", "first", "second", "second")]
    assert [t["mode"] for t in trend] == ["passive", "active_assisted"] * 2
    with pytest.raises(ConfigError, match="no session record of patient 'q'"):
        patient_trend(records, "q")


def test_exort_report_writes_the_table_and_its_figure(records: Path) -> None:
    path, text = write_interaction(records / "second")
    assert json.loads(path.read_text()) == repetition_rows(read_recorded_session(records / "second"))
    assert (records / "second" / INTERACTION_PNG).stat().st_size > 0
    assert text.splitlines()[1].split()[:3] == ["0", "0", "passive"]


def test_the_one_page_report_carries_the_interaction_figures(records: Path) -> None:
    rec = read_recorded_session(records / "first")
    report = build_report(rec)
    assert report.interaction == repetition_rows(rec)
    fig = draw(report)
    titles = {ax.get_title() for ax in fig.axes}
    assert {"assistance share [%]", "peak interaction torque [N·m]",
            "assist-as-needed gain, moved joint [N·m/rad]"} <= titles
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    legends = [legend.get_window_extent() for legend in fig.legends]
    assert all(ax.get_legend() is None for ax in fig.axes)  # keys stand outside the charts, covering none
    assert not any(box.overlaps(ax.get_tightbbox(renderer)) for box in legends for ax in fig.axes)
    assert not any("_" in t.get_text() for legend in fig.legends for t in legend.get_texts())


def test_a_session_without_an_interactive_mode_has_no_interaction_figures(records: Path, tmp_path: Path) -> None:
    session, patient = _files(tmp_path, [_exercise("passive")], {"strength": 0.5, "seed": 4})
    subprocess.run([sys.executable, "-m", "exort", "run", "--fast", "--quiet", "--socket", "off", "--rerun", "off",
                    "--session", str(session), "--patient", str(patient), "--out", str(tmp_path / "run")],
                   check=True, capture_output=True)
    report = build_report(read_recorded_session(tmp_path / "run"))
    assert report.interaction == []
    assert "assistance share [%]" not in {ax.get_title() for ax in draw(report).axes}
