"""``exort report`` on a session recorded by ``exort run --fast``: a one-page image of the expected size
whose numbers are those of the session; also from a record cut short by a crash."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from exort.cli import main
from exort.replay import load_session
from exort.report import PAGE_PX, build_report
from hal.errors import ConfigError

SESSION = """\
name: report_test
units: deg
exercises:
  - name: "Elbow flexion to 60°"
    kind: point_to_point
    repetitions: 2
    rest: 0.3
    start: {elbow_flexion: 30}
    targets:
      - {posture: {elbow_flexion: 60}, hold: 0.3}
"""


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
    rep = build_report(load_session(session))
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
    rec, full = load_session(crashed), load_session(session)
    assert 0 < rec.rows.shape[0] < full.rows.shape[0]
    assert np.array_equal(rec.rows, full.rows[: rec.rows.shape[0]], equal_nan=True)  # the whole rows before the cut
    rep = build_report(rec)
    assert rep.exercises[0].planned == 2  # from meta.json
    assert main(["report", str(crashed)]) == 0


def test_not_a_session_folder(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"cycles\.f64"):
        load_session(tmp_path)
    assert main(["report", str(tmp_path / "missing")]) == 2
