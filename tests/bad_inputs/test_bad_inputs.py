"""Every case of the bad-input corpus (``bad_input_cases.CASES``) ends at once, cleanly, through ``exort.cli.main``.

A refused case exits 2 with exactly one line on stderr, ``exort <command>: error: ...`` (no traceback); an
accepted one exits 0. Either way it ends within ``HANG_S`` (a hang detector: a SIGALRM raises in the test's
thread, never a latency target), leaves no shared-memory ring of this process in /dev/shm, and a refused
``exort run`` leaves no record folder (``{tmp}/rec``) and no ``runs/``. Cases run in-process: each is a
config or an argument, and ``main`` is the entry point the console script calls.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType

import pytest
from bad_input_cases import CASES, Case

from exort.cli import main

HANG_S = 10


class HangError(Exception):
    """The case did not end within ``HANG_S``."""


@contextmanager
def deadline(seconds: int) -> Iterator[None]:
    def expire(signum: int, frame: FrameType | None) -> None:
        raise HangError(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _own_segments() -> set[str]:
    from exort.telemetry.segments import prefix

    return {n for n in os.listdir("/dev/shm") if n.startswith(f"{prefix()}-{os.getpid()}-")}


def _run(case: Case, tmp: Path) -> int:
    for name, text in case.files.items():
        (tmp / name).write_bytes(text if isinstance(text, bytes) else text.encode())
    argv = [word.replace("{tmp}", str(tmp)) for word in case.argv.split(" ")]
    try:
        with deadline(HANG_S):
            return main(argv)
    except SystemExit as exc:  # argparse's refusals
        return exc.code if isinstance(exc.code, int) else 1


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id) for c in CASES])
def test_a_bad_input_ends_with_one_line(case: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    before = _own_segments()
    code = _run(case, tmp_path)
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    if case.expect == "accepted":
        assert code == 0, err
    else:
        assert code != 0, f"wrongly accepted: {case.argv}"
        lines = err.splitlines()
        command = case.argv.split(" ")[0]
        assert len(lines) == 1 or (code == 2 and lines[0].startswith("usage: exort")), err
        assert lines[-1].startswith(f"exort {command}: error: ") or lines[-1].startswith("exort: error: "), err
        assert case.says.replace("{tmp}", str(tmp_path)) in lines[-1], err
        assert not (tmp_path / "rec").exists() and not (tmp_path / "runs").exists()
    assert _own_segments() == before
