"""Session records as Parquet and as SQL: typed columns with units, code names for the coded channels,
torn tails left out, and ``exort runs`` over several records."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from exort.cli import main
from exort.records.catalog import open_catalog
from exort.records.parquet import CODE_TABLES, record_to_parquet

COLUMNS = ["cycle", "t", "run_state", "action", "write_status", "exercise", "q.elbow", "tau.elbow"]
UNITS = {"cycle": "", "t": "s", "run_state": "", "action": "", "write_status": "", "exercise": "",
         "q": "rad", "tau": "N*m"}


def make_record(folder: Path, rows: int, *, patient: str = "default", peak: float = 3.0, torn: bool = False,
                fault: bool = False) -> np.ndarray:
    """A record folder in ``exort.records.record``'s format with ``rows`` cycles; returns its table."""
    folder.mkdir(parents=True)
    k = np.arange(rows, dtype=float)
    table = np.column_stack([k, k * 1e-3, np.where(k < rows // 2, 3.0, 6.0), np.zeros(rows), np.zeros(rows),
                             k // 10, np.sin(k), peak * np.cos(k)])
    table[0, 2] = -1.0  # an unknown run-state code
    data = table.astype("<f8").tobytes() + (b"\x01\x02\x03" if torn else b"")
    (folder / "cycles.f64").write_bytes(data)
    meta = {"session": "s", "patient": f"/x/{patient}.yaml", "controller": "pd_gravity", "started": folder.name,
            "columns": COLUMNS, "units": UNITS, "table": {"file": "cycles.f64", "dtype": "<f8", "row_width": 8}}
    (folder / "meta.json").write_text(json.dumps(meta))
    events = [{"kind": "transition", "cycle": 0, "t_wall": 1.8e9, "cause": "session start", "value": None}]
    if fault:
        events.append({"kind": "fault", "cycle": 5, "t_wall": 1.8e9 + 1, "cause": "overspeed", "joint": "elbow",
                       "value": 4.2, "limit": 3.5})
    lines = "".join(json.dumps(e) + "\n" for e in events) + ('{"kind": "tra' if torn else "")
    (folder / "events.jsonl").write_text(lines)
    summary = {"outcome": "completed", "duration_s": rows * 1e-3, "peak_torque_nm": {"elbow": peak},
               "safety": {"final_state": "SAFE_OFF", "events": events}}
    (folder / "summary.json").write_text(json.dumps(summary))
    return table


def test_the_cycles_table_keeps_every_value_with_its_type_unit_and_code_names(tmp_path: Path) -> None:
    table = make_record(tmp_path / "r", 50, torn=True)
    cycles, events = record_to_parquet(tmp_path / "r")
    t = pq.read_table(cycles)
    assert t.num_rows == 50  # the torn tail is left out
    assert t.column("q.elbow").to_numpy().tolist() == table[:, 6].tolist()
    assert str(t.schema.field("cycle").type) == "int64"
    assert t.schema.field("tau.elbow").metadata == {b"unit": b"N*m"}
    states = t.column("run_state").to_pylist()
    assert states[0] is None and states[1] == "RUNNING" and states[-1] == "SAFE_OFF"
    assert json.loads(t.schema.metadata[b"exort.codes"])["run_state"] == list(CODE_TABLES["run_state"])
    assert pq.read_table(events).num_rows == 1  # the cut event line is left out


def test_exort_runs_lists_every_record_and_answers_sql(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    make_record(tmp_path / "runs" / "a", 40, patient="p1", peak=2.0)
    make_record(tmp_path / "runs" / "nested" / "b", 60, patient="p2", peak=5.0, fault=True)
    con = open_catalog(tmp_path / "runs")
    assert con.execute("SELECT count(*) FROM sessions").fetchone() == (2,)
    assert con.execute("SELECT count(*) FROM cycles").fetchone() == (100,)
    by_patient = dict(con.execute("SELECT patient, max(abs(\"tau.elbow\")) FROM cycles JOIN sessions "
                                  "USING (folder) GROUP BY patient").fetchall())
    assert by_patient == pytest.approx({"p1": 2.0, "p2": 5.0}, rel=1e-3)
    assert con.execute("SELECT cause, count(*) FROM events WHERE kind = 'fault' GROUP BY cause").fetchall() == [
        ("overspeed", 1)]
    assert main(["runs", str(tmp_path / "runs")]) == 0
    listing = capsys.readouterr().out.splitlines()
    assert listing[0].split()[:3] == ["started", "session", "patient"] and len(listing) == 3


def test_a_bad_query_is_one_line_naming_the_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    make_record(tmp_path / "runs" / "a", 10)
    assert main(["runs", str(tmp_path / "runs"), "--sql", "SELEC 1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("exort runs: error: --sql:") and "Traceback" not in "".join(err)


def test_an_unreadable_record_is_skipped_with_its_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    make_record(tmp_path / "runs" / "good", 10)
    make_record(tmp_path / "runs" / "bad", 10)
    (tmp_path / "runs" / "bad" / "meta.json").write_text("{not json")
    con = open_catalog(tmp_path / "runs")
    assert con.execute("SELECT count(*) FROM sessions").fetchone() == (1,)
    err = capsys.readouterr().err
    assert f"skipping {tmp_path / 'runs' / 'bad'}:" in err


def test_a_missing_folder_is_a_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["runs", str(tmp_path / "nowhere")]) == 2
    assert "not found" in capsys.readouterr().err
