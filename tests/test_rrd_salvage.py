"""``exort replay FILE.rrd`` reads what is left of a torn .rrd: Rerun reads nothing of a file cut inside a
message, the salvaged copy every message before the cut, and a whole file is copied unchanged."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rerun.chunk import RrdReader
from telemetry_samples import layout, rows

from exort.cli import main
from exort.telemetry.rerun_writer import write_rrd
from exort.telemetry.rrd_salvage import MESSAGE_HEADER, salvage_rrd
from hal.errors import ConfigError


def _chunks(path: Path) -> list[tuple[str, int]]:
    """The recording's chunks ([] for a file cut before the recording's first message: blueprint only)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no footer": read by a whole-file scan, as intended
        try:
            return [(c.entity_path, c.num_rows) for c in RrdReader(path).stream()]
        except ValueError as exc:
            assert "No recording store" in str(exc)
            return []


def message_ends(data: bytes) -> list[int]:
    """Where each message of a whole .rrd ends (12-byte file header; 16-byte kind and length headers;
    the end message, kind 0, last before the footer)."""
    ends, at = [], 12
    while True:
        kind, length = MESSAGE_HEADER.unpack_from(data, at)
        at += 16 + length
        ends.append(at)
        if kind == 0:
            return ends


@pytest.fixture(scope="module")
def whole(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rrd") / "whole.rrd"
    lay = layout()
    write_rrd(path, lay, rows(lay, 0, 3000), recording_id="salvage")
    return path


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(fraction=st.floats(0.0, 1.0, exclude_max=True))
def test_a_torn_rrd_keeps_every_message_before_the_cut(whole: Path, tmp_path: Path, fraction: float) -> None:
    data = whole.read_bytes()
    cut = 12 + int(fraction * (len(data) - 12 - 1))  # inside the file, past its header
    torn, out = tmp_path / "torn.rrd", tmp_path / "out.rrd"
    torn.write_bytes(data[:cut])
    ends = message_ends(data)
    if cut < ends[0]:
        with pytest.raises(ConfigError, match=r"torn\.rrd: cut before its first message ended"):
            salvage_rrd(torn, out)
        return
    kept = salvage_rrd(torn, out)
    assert not kept.whole and out.read_bytes() == data[: kept.kept]
    assert kept.kept == max(end for end in ends if end <= cut)  # every message before the cut, no more
    salvaged, original = _chunks(out), _chunks(whole)
    assert salvaged == original[: len(salvaged)]  # the same chunks, in order, up to the cut


def test_a_whole_rrd_is_copied_unchanged(whole: Path, tmp_path: Path) -> None:
    kept = salvage_rrd(whole, tmp_path / "copy.rrd")
    assert kept.whole and (tmp_path / "copy.rrd").read_bytes() == whole.read_bytes()


def test_replay_salvages_a_torn_rrd_and_refuses_another_file(
        whole: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = whole.read_bytes()
    torn = tmp_path / "telemetry.rrd"
    torn.write_bytes(data[: len(data) // 2])
    with pytest.raises(RuntimeError, match="exceeds file size"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        list(RrdReader(torn).stream())  # Rerun reads nothing of it
    assert main(["replay", str(torn)]) == 0
    out = tmp_path / "telemetry.replay.rrd"
    assert f"wrote {out} from {torn} (torn: kept " in capsys.readouterr().out
    assert len(_chunks(out)) > 0
    (tmp_path / "not.rrd").write_bytes(b"PK\x03\x04 a zip")
    with pytest.raises(ConfigError, match=r"not\.rrd: not an \.rrd file"):
        salvage_rrd(tmp_path / "not.rrd", tmp_path / "x.rrd")
