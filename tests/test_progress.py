"""The progress bars' policy (``exort.progress``): a bar with an ETA on a terminal, nothing in a pipe or
under ``--quiet``, a bar anywhere under ``--progress``; and the commands' options that choose it."""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from exort.cli import build_parser, main
from exort.progress import mode_of, progress, set_mode
from exort.records.record import RecordWriter
from exort.telemetry.ring import Ring, SampleLayout


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture(autouse=True)
def default_mode() -> Iterator[None]:
    set_mode("auto")
    yield
    set_mode("auto")


def _draw(stream: io.StringIO) -> str:
    with progress(8, "sweep s1", unit=" runs", stream=stream) as bar:
        for done in range(1, 9):
            bar.update_to(done)
        bar.note("best J 0.5")
    return stream.getvalue()


def test_a_terminal_gets_a_bar_with_an_eta() -> None:
    shown = _draw(_Terminal())
    assert "sweep s1" in shown and "ETA" in shown and "8/8 runs" in shown and "best J 0.5" in shown


def test_a_pipe_gets_no_bar_unless_forced() -> None:
    assert _draw(io.StringIO()) == ""
    set_mode("always")
    assert "ETA" in _draw(io.StringIO())


def test_quiet_draws_nothing_even_on_a_terminal_but_keeps_written_lines() -> None:
    set_mode("never")
    stream = _Terminal()
    with progress(3, "tune pd", stream=stream) as bar:
        bar.update_to(3)
        bar.write("generation 1/3: best J = 0.5")
        assert not bar.shown
    assert stream.getvalue() == "generation 1/3: best J = 0.5\n"


@pytest.mark.parametrize("command", ["tune", "sweep", "compare", "simulate", "replay", "report", "export", "runs"])
def test_every_long_command_takes_quiet_and_progress(command: str) -> None:
    first = {"tune": ["paper_s1", "--controller", "smc"], "runs": []}.get(command, ["x"])
    parser = build_parser()
    assert mode_of(parser.parse_args([command, *first])) == "auto"
    assert mode_of(parser.parse_args([command, *first, "--quiet"])) == "never"
    assert mode_of(parser.parse_args([command, *first, "--progress"])) == "always"
    with pytest.raises(SystemExit):
        parser.parse_args([command, *first, "--quiet", "--progress"])


def test_a_command_s_mode_ends_with_it() -> None:
    assert main(["report", "no-such-folder", "--quiet"]) == 2
    assert "ETA" in _draw(_Terminal())


def test_export_shows_its_bar_only_when_asked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ring = Ring(SampleLayout([("cycle", 1, "", False), ("q", 2, "rad", True)], ["a", "b"]), capacity=64)
    rec = RecordWriter(ring, tmp_path / "rec")
    rec.start({})
    for k in range(10):
        ring.push(np.array([k, 0.0, 1.0]))
    rec.close()
    csv = str(tmp_path / "t.csv")
    assert main(["export", str(tmp_path / "rec"), "--csv", csv, "--progress"]) == 0
    assert "ETA" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "rec"), "--csv", csv, "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert main(["export", str(tmp_path / "rec"), "--csv", csv]) == 0  # stderr captured: not a terminal
    assert capsys.readouterr().err == ""
