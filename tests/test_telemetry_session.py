"""End to end through ``exort run --fast`` with an e-stop drill: the session leaves its record, a saved
.rrd plotted at the default rate with every state change, a flight-recorder dump holding the seconds
before the e-stop, a replay .rrd and a report image."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from PIL import Image
from rerun.chunk import RrdReader
from telemetry_samples import elbow_session_yaml
from test_telemetry_rrd import row_counts, scalar_column

from exort.cli import main
from exort.records.replay import read_recorded_session, replay
from exort.records.report import PAGE_PX, build_report, write_report
from exort.telemetry.ring import run_state_code
from exort.telemetry.sinks import DEFAULT_RERUN_RATE_HZ

SESSION = elbow_session_yaml("telemetry_test", "Elbow flexion", """\
  - name: "Shoulder swing"
    kind: cyclic
    repetitions: 3
    center: {shoulder_flexion: 20}
    amplitude: {shoulder_flexion: 10}
    period: 3.0
""")
ESTOP_S = 12.0  # inside the second exercise (it runs from about 6.4 s to 18 s)
FLIGHT_S = 10.0  # the flight recorder's default history


def texts(path: Path, entity: str) -> list[str]:
    """The TextLog texts of an entity, in time order."""
    rows = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == entity and not chunk.is_static:
            batch = chunk.to_record_batch()
            times = batch.column("time").cast(pa.int64()).to_pylist()
            rows += zip(times, (t[0] for t in batch.column("TextLog:text").to_pylist()), strict=True)
    return [text for _, text in sorted(rows)]


@pytest.fixture(scope="module")
def session_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    """``exort run --fast`` with an e-stop at ESTOP_S; returns (session folder, cycles run)."""
    tmp = tmp_path_factory.mktemp("session")
    yaml = tmp / "telemetry_test.yaml"
    yaml.write_text(SESSION)
    out = tmp / "run"
    code = main(["run", "--fast", "--quiet", "--session", str(yaml), "--out", str(out),
                 "--rerun", "save", str(out / "telemetry.rrd"), "--inject", f"estop@{ESTOP_S}"])
    assert code == 0  # the drill's e-stop was detected
    summary = json.loads((out / "summary.json").read_text())
    rerun = summary["telemetry"]["rerun"]
    assert rerun["dropped"] == 0 and "error" not in rerun
    return out, int(summary["cycles"])


def test_saved_rrd_plots_at_the_default_rate_and_keeps_every_state_change(session_dir: tuple[Path, int]) -> None:
    out, cycles = session_dir
    path = out / "telemetry.rrd"
    counts = row_counts(path)
    joints = read_recorded_session(out).layout.joint_names
    # 1 kHz from t = 0 at the default plotted rate: the first row of each 1/rate slot
    per_slot = round(1000.0 / DEFAULT_RERUN_RATE_HZ)
    plotted = (cycles - 1) // per_slot + 1
    for j in joints:
        for signal in ("position", "position_deg", "velocity", "error", "torque"):
            assert counts[f"/joints/{j}/{signal}"] == plotted
    t, _ = scalar_column(path, f"/joints/{joints[0]}/position")
    np.testing.assert_allclose(np.diff(t), per_slot * 1e-3, atol=1e-9)
    assert counts["/timing/compute"] == plotted
    assert any(e.startswith("/controller/") for e in counts)  # the controller's diagnostics
    states = [text.split()[-1] for text in texts(path, "/log/state")]
    assert states == ["ARMING", "RUNNING", "ESTOP"]  # HOLD -> RUNNING happen in one cycle: never sampled
    assert counts["/log/events"] >= 4  # the safety event log: arm, armed, start, the e-stop


def test_flight_recorder_dump_holds_the_seconds_before_the_fault(session_dir: tuple[Path, int]) -> None:
    out, _ = session_dir
    dumps = sorted(out.glob("flight_*.csv"))
    assert len(dumps) == 1 and dumps[0].with_suffix(".rrd").exists()
    table = np.loadtxt(dumps[0], delimiter=",", skiprows=1)
    lay = read_recorded_session(out).layout
    t = table[:, lay.slice("t")][:, 0]
    state = table[:, lay.slice("run_state")][:, 0]
    estop_t = t[np.argmax(state == run_state_code("ESTOP"))]
    assert estop_t == pytest.approx(ESTOP_S, abs=1e-9)
    assert t[0] == pytest.approx(ESTOP_S - FLIGHT_S, abs=1e-9)  # the seconds before, at full rate
    np.testing.assert_allclose(np.diff(t), 1e-3, rtol=1e-6)
    assert np.all(state[t < estop_t] != run_state_code("ESTOP"))
    assert "ESTOP" in dumps[0].name
    # the same samples as the session record (which keeps 8 significant digits)
    rec = read_recorded_session(out)
    rec_t = rec.layout.view(rec.rows, "t")[:, 0]
    same = rec.rows[(rec_t >= t[0] - 1e-9) & (rec_t <= t[-1] + 1e-9)]
    np.testing.assert_allclose(table, same, rtol=1e-7, atol=1e-300)
    assert row_counts(dumps[0].with_suffix(".rrd"))["/joints/elbow_flexion/position"] == len(t)


def test_replay_writes_a_valid_rrd(session_dir: tuple[Path, int], tmp_path: Path) -> None:
    out, cycles = session_dir
    path = replay(out, tmp_path / "replay.rrd")
    counts = row_counts(path)
    assert counts["/joints/shoulder_flexion/position"] == cycles
    assert counts["/log/state"] >= 2
    live = row_counts(out / "telemetry.rrd")
    assert {e for e in counts if not e.startswith("/log/")} == {e for e in live if not e.startswith("/log/")}


def test_report_image_and_content(session_dir: tuple[Path, int], tmp_path: Path) -> None:
    out, _ = session_dir
    png = write_report(out, tmp_path / "report.png")
    with Image.open(png) as im:
        assert im.size == PAGE_PX
    rep = build_report(read_recorded_session(out))
    assert [e.name for e in rep.exercises] == ["Elbow flexion", "Shoulder swing"]
    elbow = {j.name: j for j in rep.exercises[0].joints}["elbow_flexion"]
    assert elbow.moved and elbow.target[1] == pytest.approx(60.0, abs=0.5)  # the exercise's target range
    assert elbow.achieved[1] == pytest.approx(60.0, abs=2.0)  # the arm got there
    assert rep.exercises[0].repetitions == 2 and rep.exercises[0].planned == 2
    assert [s.state for s in rep.stops] == ["ESTOP"] and rep.stops[0].exercise == 1
    assert "estop" in rep.stops[0].cause  # from the safety event log
    assert rep.exercises[1].interrupted  # the e-stop came during the swing
