"""``exort report`` on a session recorded by ``exort run --fast``: a one-page image of the expected size
whose numbers are those of the session; also from a record cut short by a crash."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from telemetry_samples import elbow_session_yaml

from exort.cli import main
from exort.records.record import RecordWriter
from exort.records.replay import read_recorded_session
from exort.records.report import PAGE_PX, Stop, build_report, draw
from hal.errors import ConfigError

SESSION = elbow_session_yaml("report_test", "Elbow flexion to 60°")


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("report")
    yaml = tmp / "report_test.yaml"
    yaml.write_text(SESSION)
    out = tmp / "run"
    assert main(["run", "--fast", "--quiet", "--session", str(yaml), "--out", str(out), "--rerun", "off"]) == 0
    return out


def test_report_png_and_pdf(session: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(session)]) == 0
    with Image.open(session / "report.png") as im:
        assert im.size == PAGE_PX
    assert main(["report", str(session), "-o", str(tmp_path / "r.pdf")]) == 0
    assert (tmp_path / "r.pdf").read_bytes().startswith(b"%PDF")
    assert "wrote" in capsys.readouterr().out


def test_report_numbers_are_the_sessions(session: Path) -> None:
    rep = build_report(read_recorded_session(session))
    assert len(rep.exercises) == 1 and rep.stops == []
    ex = rep.exercises[0]
    assert ex.name == "Elbow flexion to 60°" and ex.repetitions == 2 and ex.planned == 2 and not ex.interrupted
    joints = {j.name: j for j in ex.joints}
    elbow = joints["elbow_flexion"]
    assert elbow.target == pytest.approx((30.0, 60.0), abs=0.01)  # the posture of the session file
    assert elbow.coverage == pytest.approx(1.0, abs=0.1)  # the arm followed
    assert [n for n, j in joints.items() if j.moved] == ["elbow_flexion"]  # the others were held
    assert 0.0 < elbow.rms_error_deg < 5.0 and elbow.torque_rms > 0.0


def test_report_of_a_crashed_session(session: Path, tmp_path: Path) -> None:
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    data = (session / "cycles.f64").read_bytes()
    (crashed / "cycles.f64").write_bytes(data[: len(data) * 2 // 3 - 7])  # cut mid-row, no summary.json
    (crashed / "meta.json").write_bytes((session / "meta.json").read_bytes())
    rec, full = read_recorded_session(crashed), read_recorded_session(session)
    assert 0 < rec.rows.shape[0] < full.rows.shape[0]
    assert np.array_equal(rec.rows, full.rows[: rec.rows.shape[0]], equal_nan=True)  # the whole rows before the cut
    rep = build_report(rec)
    assert rep.exercises[0].planned == 2  # from meta.json
    assert main(["report", str(crashed)]) == 0


def test_a_repetition_cut_by_a_kill_is_interrupted_not_done(session: Path, tmp_path: Path) -> None:
    """A record that ends in the middle of a repetition (a killed run: no stop, no summary) has only the
    repetitions before it done; the one it ends in is interrupted."""
    full = read_recorded_session(session)
    lay, rows = full.layout, full.rows
    rep = lay.view(rows, "repetition")[:, 0]
    last = np.flatnonzero(rep == rep.max())
    cut = int(last[len(last) // 2])  # half-way through the last repetition
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / "cycles.f64").write_bytes(rows[:cut].astype("<f8").tobytes())
    (killed / "meta.json").write_bytes((session / "meta.json").read_bytes())
    ex = build_report(read_recorded_session(killed)).exercises[0]
    done_before_cut = sum(1 for r in np.unique(rep[rep >= 0]) if np.flatnonzero(rep == r)[-1] < cut - 1)
    assert ex.repetitions == done_before_cut and ex.interrupted


def test_a_repetition_paused_and_resumed_is_done(tmp_path: Path) -> None:
    """A pause in the last repetition, then a resume: the session completes, and the report's repetitions
    are the session's (the runtime's count), none interrupted; the pause is a stop."""
    from exort.assembly.build import assemble
    from exort.assembly.summary import summarise
    from safety.state import Event

    (tmp_path / "report_test.yaml").write_text(SESSION)
    run = assemble(session=str(tmp_path / "report_test.yaml"), fast=True)
    loop, sup = run.loop, run.supervisor
    record = RecordWriter(loop.ring, tmp_path / "run")
    record.start({"exercises": [{"name": e.name, "repetitions": e.repetitions} for e in run.session.exercises]})
    last_rep = run.session.exercises[0].repetitions - 1
    paused_at: list[int] = []

    def operator(lp: object) -> None:
        ref = run.reference
        if not paused_at and ref.repetition == last_rep and ref.exercise == 0:
            sup.request(Event.PAUSE, "operator", "test pause")
            paused_at.append(loop.cycle)
        elif paused_at and loop.cycle == paused_at[0] + 500:
            sup.request(Event.RESUME, "operator", "test resume")

    try:
        outcome = loop.run(on_cycle=operator, every=50)
    finally:
        loop.joints.shutdown()
        record.close()
    summary = summarise(run, outcome, 0.0)
    record.write_summary(summary)
    assert outcome == "completed" and paused_at
    rep = build_report(read_recorded_session(tmp_path / "run"))
    ex = rep.exercises[0]
    assert ex.repetitions == summary["repetitions_done"] == ex.planned and not ex.interrupted
    assert [s.state for s in rep.stops] == ["PAUSED"] and rep.stops[0].repetition == last_rep


def test_not_a_session_folder(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"cycles\.f64"):
        read_recorded_session(tmp_path)
    assert main(["report", str(tmp_path / "missing")]) == 2


def test_the_report_names_the_patient_the_session_and_its_record(session: Path) -> None:
    rep = build_report(read_recorded_session(session))
    assert "Patient: default" in rep.title and "Session: Report test" in rep.title
    assert f"record {session.name}" in rep.details and "completed as planned" in rep.details


def _page_words(fig: Any) -> list[str]:
    """Every text on the page but the technical footer."""
    texts = [t.get_text() for t in fig.texts if not t.get_text().startswith("technical:")]
    for ax in fig.axes:
        texts += [ax.get_title(loc=loc) for loc in ("left", "center")] + [ax.get_xlabel(), ax.get_ylabel()]
        texts += [t.get_text() for t in (*ax.texts, *ax.get_xticklabels(), *ax.get_yticklabels())]
        if ax.get_legend() is not None:
            texts += [t.get_text() for t in ax.get_legend().get_texts()]
    texts += [t.get_text() for legend in fig.legends for t in legend.get_texts()]
    return [t for t in texts if t]


def test_the_page_speaks_a_clinicians_words(session: Path) -> None:
    rep = build_report(read_recorded_session(session))
    rep.stops.append(Stop(72.5, "ESTOP", 0, 1, "operator: emergency stop button"))
    words = _page_words(draw(rep))
    page = "\n".join(words)
    assert "Elbow flexion" in page and "at 1:12: emergency stop (exercise 1, repetition 2)" in page
    for jargon in ("RMS", "ESTOP", "SAFE_OFF", "_", "deg]"):
        assert not [w for w in words if jargon in w], jargon


def test_the_report_legends_cover_no_chart_nor_its_title(session: Path) -> None:
    fig = draw(build_report(read_recorded_session(session)))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    legends = [legend.get_window_extent() for legend in fig.legends]
    assert legends and all(ax.get_legend() is None for ax in fig.axes)  # keys stand outside the charts
    assert not any(box.overlaps(ax.get_tightbbox(renderer)) for box in legends for ax in fig.axes)
