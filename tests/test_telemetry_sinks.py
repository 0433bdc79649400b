"""Sink options: parsing, the default, and `serve` listening on loopback only."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from exort.telemetry.sinks import SinkSpec, default_sinks, open_recording, parse_sinks
from hal.errors import ConfigError


def listening(port: int) -> list[str]:
    """Local addresses of TCP sockets in LISTEN state on ``port`` (from /proc/net/tcp and tcp6)."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            addr, state = fields[1], fields[3]
            host, port_hex = addr.rsplit(":", 1)
            if state == "0A" and int(port_hex, 16) == port:
                found.append(host)
    return found


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_serve_binds_loopback_only() -> None:
    port = free_port()
    rec = open_recording([SinkSpec("serve", str(port))], blueprint=None, recording_id="serve")
    assert rec is not None
    try:
        hosts = listening(port)
        assert hosts == ["0100007F"]  # 127.0.0.1 in /proc/net/tcp byte order; nothing on 0.0.0.0 or ::
        with socket.create_connection(("127.0.0.1", port), timeout=2):
            pass
    finally:
        rec.disconnect()


def test_parse_sinks() -> None:
    assert parse_sinks(None) is None
    assert parse_sinks([["off"]]) == []
    specs = parse_sinks([["save", "x.rrd"], ["serve", "9999"], ["connect"], ["spawn"]])
    assert specs == [SinkSpec("save", "x.rrd"), SinkSpec("serve", "9999"), SinkSpec("connect"), SinkSpec("spawn")]
    for bad, word in (
        ([["svae", "x.rrd"]], "unknown sink"),
        ([["save"]], "FILE.rrd"),
        ([["save", "x.csv"]], ".rrd"),
        ([["serve", "http"]], "port"),
        ([["off"], ["spawn"]], "cannot be combined"),
        ([["spawn", "now"]], "no argument"),
    ):
        with pytest.raises(ConfigError, match=word):
            parse_sinks(bad)


def test_default_sinks(tmp_path: Path) -> None:
    assert default_sinks(tmp_path, display=False) == [SinkSpec("save", str(tmp_path / "telemetry.rrd"))]
    assert [s.kind for s in default_sinks(tmp_path, display=True)] == ["save", "spawn"]


def test_save_into_missing_folder_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        open_recording([SinkSpec("save", str(tmp_path / "nope" / "x.rrd"))], blueprint=None, recording_id="x")


def test_spawn_without_display_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ConfigError, match="no display"):
        open_recording([SinkSpec("spawn")], blueprint=None, recording_id="x")
