"""A joint interface that fails to shut down (a CAN drive still powered after deactivate()) must not cost
the session its record, event log, telemetry and summary: they are closed and written, and the failure is
in the summary and the exit status."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_cli_validation import SHORT_SESSION

from drivers.sim_backend.driver import SimJointInterface
from exort.cli import main
from hal.errors import CommTimeoutError


def test_a_failed_shutdown_is_reported_after_everything_is_closed(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def stuck(self: SimJointInterface) -> None:
        raise CommTimeoutError("deactivate: power stage still on after 2 s of quick_stop: node 4 (elbow_flexion)")

    monkeypatch.setattr(SimJointInterface, "_deactivate", stuck)
    session = tmp_path / "short.yaml"
    session.write_text(SHORT_SESSION)
    out, summary = tmp_path / "rec", tmp_path / "s.json"
    assert main(["run", "--fast", "--quiet", "--rerun", "off", "--hold", "0.1", "--session", str(session),
                 "--out", str(out), "--json", str(summary)]) == 1
    s = json.loads(summary.read_text())
    assert json.loads((out / "summary.json").read_text())["shutdown_error"] == s["shutdown_error"]  # the record's too
    assert s["shutdown_error"] == "deactivate: power stage still on after 2 s of quick_stop: node 4 (elbow_flexion)"
    assert s["outcome"] == "completed"  # the session itself ran to its end
    assert (out / "events.jsonl").read_text().strip()  # the event log was closed, with its records
    assert "shutdown failed" in capsys.readouterr().err
