"""End to end on the real control loop (lockstep simulator): a session with an injected fault leaves a
session record, a saved .rrd with one row per cycle, a flight-recorder dump holding the seconds before the
fault, a replay .rrd and a report image."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from test_telemetry_rrd import row_counts

from exort.commands.run import assemble
from exort.record import SessionRecord
from exort.replay import load_session, replay
from exort.report import PAGE_PX, build_report, write_report
from exort.telemetry.ring import run_state_code
from exort.telemetry.session import SessionTelemetry
from exort.telemetry.sinks import SinkSpec
from hal.types import FloatArray, JointCommand, JointState
from safety.verdict import Action, Verdict

SESSION = """\
name: telemetry_test
units: deg
exercises:
  - name: "Elbow flexion"
    kind: point_to_point
    repetitions: 2
    rest: 0.3
    start: {elbow_flexion: 30}
    targets:
      - {posture: {elbow_flexion: 60}, hold: 0.3}
  - name: "Shoulder swing"
    kind: cyclic
    repetitions: 3
    center: {shoulder_flexion: 20}
    amplitude: {shoulder_flexion: 10}
    period: 3.0
"""
FAULT_S = 12.0  # inside the second exercise (it runs from 6.4 s to 18 s)
FLIGHT_S = 3.0


@dataclass
class FaultAt:
    """A supervisor that reports FAULT (torque off) from ``cycle`` on, and passes through before it."""

    inner: Any
    cycle: int

    faulted: bool = False

    def check(self, cycle: int, state: JointState, *, overrun: bool = False) -> Verdict:
        if cycle >= self.cycle:
            self.faulted = True
            return Verdict(Action.TORQUE_OFF, "FAULT", "injected fault", entered=cycle == self.cycle, category=0)
        return self.inner.check(cycle, state, overrun=overrun)  # type: ignore[no-any-return]

    def limit(self, tau: FloatArray | None, q_ref: FloatArray | None = None) -> JointCommand:
        if self.faulted:
            return JointCommand.torque_off(5)  # category 0: torque off, brakes
        return self.inner.limit(tau, q_ref)  # type: ignore[no-any-return]

    def controller_failed(self, exc: BaseException) -> None:
        self.inner.controller_failed(exc)


@pytest.fixture(scope="module")
def session_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    """Run the session in lockstep with a fault at FAULT_S; returns (session folder, cycles run)."""
    tmp = tmp_path_factory.mktemp("session")
    yaml = tmp / "telemetry_test.yaml"
    yaml.write_text(SESSION)
    run = assemble(session=str(yaml), fast=True, hold_s=0.5)
    loop = run.loop
    rate = run.rate_hz
    loop.supervisor = FaultAt(loop.supervisor, round(FAULT_S * rate))
    out = tmp / "run"
    record = SessionRecord(loop.ring, out)
    record.start({"session": run.session.name,
                  "exercises": [{"name": e.name, "repetitions": e.repetitions} for e in run.session.exercises]})
    tel = SessionTelemetry(loop.ring, out, [SinkSpec("save", str(out / "telemetry.rrd"))], rate_hz=rate,
                           recording_id="test", exercise_names=tuple(e.name for e in run.session.exercises),
                           flight_seconds=FLIGHT_S)
    for w in (record, *tel.workers):
        loop.watch(w)
    tel.start()
    try:
        outcome = loop.run(max_cycles=round((FAULT_S + 1.5) * rate))
    finally:
        loop.joints.shutdown()
        record.close()
        tel.close()
    assert outcome == "max_cycles"
    assert all(w.error is None for w in tel.workers)
    assert tel.summary()["rerun"]["dropped"] == 0
    record.write_summary({"outcome": "fault"})
    return out, loop.cycle


def test_saved_rrd_has_one_row_per_cycle(session_dir: tuple[Path, int]) -> None:
    out, cycles = session_dir
    counts = row_counts(out / "telemetry.rrd")
    joints = load_session(out).layout.joint_names
    for j in joints:
        for signal in ("position", "velocity", "error", "torque"):
            assert counts[f"/joints/{j}/{signal}"] == cycles
    assert counts["/timing/compute"] == cycles
    assert any(e.startswith("/controller/") for e in counts)  # the controller's diagnostics
    assert counts["/log/state"] >= 2  # RUNNING at the start, then FAULT


def test_flight_recorder_dump_holds_the_seconds_before_the_fault(session_dir: tuple[Path, int]) -> None:
    out, _ = session_dir
    dumps = sorted(out.glob("flight_*.csv"))
    assert len(dumps) == 1 and dumps[0].with_suffix(".rrd").exists()
    table = np.loadtxt(dumps[0], delimiter=",", skiprows=1)
    lay = load_session(out).layout
    t = table[:, lay.slice("t")][:, 0]
    state = table[:, lay.slice("run_state")][:, 0]
    fault_t = t[np.argmax(state == run_state_code("FAULT"))]
    assert fault_t == pytest.approx(FAULT_S, abs=1e-9)
    assert t[0] == pytest.approx(FAULT_S - FLIGHT_S, abs=1e-9)  # the seconds before, at full rate
    np.testing.assert_allclose(np.diff(t), 1e-3, rtol=1e-6)
    assert np.all(state[t < fault_t] != run_state_code("FAULT"))
    # the same samples as the session record (which keeps 8 significant digits)
    rec = load_session(out)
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
    rep = build_report(load_session(out))
    assert [e.name for e in rep.exercises] == ["Elbow flexion", "Shoulder swing"]
    elbow = {j.name: j for j in rep.exercises[0].joints}["elbow_flexion"]
    assert elbow.moved and elbow.target[1] == pytest.approx(60.0, abs=0.5)  # the exercise's target range
    assert elbow.achieved[1] == pytest.approx(60.0, abs=2.0)  # the arm got there
    assert rep.exercises[0].repetitions == 2 and rep.exercises[0].planned == 2
    assert [s.state for s in rep.stops] == ["FAULT"] and rep.stops[0].exercise == 1
    assert rep.exercises[1].interrupted  # the fault came during the swing
