"""A record folder is one run's: two runs started in the same second get two folders, and a folder that
holds a record is refused, never opened for writing (its rows are left as they were)."""

from __future__ import annotations

import json
import multiprocessing
import multiprocessing.queues
import multiprocessing.synchronize
import threading
from pathlib import Path

import pytest
from test_cli_validation import SHORT_SESSION

from exort.cli import main
from exort.records.folder import new_record_folder
from exort.records.record import RecordWriter, read_record
from exort.telemetry.ring import Ring, SampleLayout
from hal.errors import ConfigError


def _ring() -> Ring:
    return Ring(SampleLayout([("cycle", 1, "", False)]), capacity=64)


def _new_folder_in_thread(base: str, name: str, start: threading.Barrier, out: list[str]) -> None:
    start.wait()
    out.append(str(new_record_folder(Path(base), name)))


def test_folders_created_at_once_by_threads_are_distinct(tmp_path: Path) -> None:
    n = 16
    start, made = threading.Barrier(n), []  # list.append is atomic
    threads = [threading.Thread(target=_new_folder_in_thread, args=(str(tmp_path), "s-20260101-000000", start, made))
               for _ in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(set(made)) == n
    assert sorted(Path(p).name for p in made) == sorted(
        ["s-20260101-000000"] + [f"s-20260101-000000-{k}" for k in range(2, n + 1)])


def _new_folder_in_process(base: str, name: str, start: multiprocessing.synchronize.Barrier,
                           out: multiprocessing.queues.Queue[str]) -> None:
    start.wait()
    out.put(str(new_record_folder(Path(base), name)))


def test_folders_created_at_once_by_processes_are_distinct(tmp_path: Path) -> None:
    ctx = multiprocessing.get_context("spawn")
    n = 4
    start, made = ctx.Barrier(n), ctx.Queue()
    procs = [ctx.Process(target=_new_folder_in_process, args=(str(tmp_path), "s", start, made)) for _ in range(n)]
    for p in procs:
        p.start()
    paths = [made.get() for _ in range(n)]  # waits for each process's answer
    for p in procs:
        p.join()
        assert p.exitcode == 0
    assert len(set(paths)) == n and all(Path(p).is_dir() for p in paths)


def _claim(directory: str, start: threading.Barrier, outcomes: list[str]) -> None:
    rec = RecordWriter(_ring(), directory)
    start.wait()
    try:
        rec.start({"claimant": threading.get_ident()})
    except ConfigError as exc:
        outcomes.append(str(exc))
    else:
        outcomes.append("started")
    rec.close()


def test_of_writers_claiming_one_folder_at_once_exactly_one_starts(tmp_path: Path) -> None:
    n = 8
    start, outcomes = threading.Barrier(n), []
    threads = [threading.Thread(target=_claim, args=(str(tmp_path / "rec"), start, outcomes)) for _ in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert outcomes.count("started") == 1
    assert all("holds a session record already" in o for o in outcomes if o != "started")


def test_a_record_is_never_opened_for_writing_again(tmp_path: Path) -> None:
    ring = _ring()
    first = RecordWriter(ring, tmp_path / "rec")
    first.start({"run": 1})
    row = ring.layout.row()
    for k in range(10):
        row[0] = k
        ring.push(row)
    first.close()
    table = (tmp_path / "rec" / "cycles.f64").read_bytes()
    second = RecordWriter(_ring(), tmp_path / "rec")
    with pytest.raises(ConfigError, match=r"rec: holds a session record already \(cycles\.f64\)"):
        second.start({"run": 2})
    second.close()
    assert (tmp_path / "rec" / "cycles.f64").read_bytes() == table  # not truncated
    assert json.loads((tmp_path / "rec" / "meta.json").read_text())["run"] == 1
    assert read_record(tmp_path / "rec")[1][:, 0].tolist() == list(range(10))


def _run(tmp_path: Path, *extra: str) -> int:
    session = tmp_path / "short.yaml"
    session.write_text(SHORT_SESSION)
    return main(["run", "--fast", "--quiet", "--rerun", "off", "--hold", "0.1", "--session", str(session), *extra])


def test_two_runs_started_in_the_same_second_get_two_folders(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import exort.commands.run

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(exort.commands.run.time, "strftime", lambda fmt: "20260101-120000")  # one second
    assert _run(tmp_path) == 0
    assert _run(tmp_path) == 0
    folders = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert folders == ["short-20260101-120000", "short-20260101-120000-2"]
    for name in folders:  # each a whole record of its own run
        rec = tmp_path / "runs" / name
        summary = json.loads((rec / "summary.json").read_text())
        assert summary["record"] == str(Path("runs") / name) and summary["outcome"] == "completed"
        labels, table = read_record(rec)
        assert table.shape[0] == summary["record_rows"] > 0
        assert table[:, labels.index("cycle")].tolist() == list(range(table.shape[0]))


def test_run_refuses_an_out_folder_that_holds_a_record(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rec"
    assert _run(tmp_path, "--out", str(out)) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    assert _run(tmp_path, "--out", str(out)) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"{out}: holds a session record already (cycles.f64); give a new folder")
    assert len(err.splitlines()) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
