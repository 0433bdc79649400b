"""Where a live recording goes: the ``--rerun`` sinks of ``exort run``, in any combination.

``--rerun`` is repeatable; each use is one sink::

    --rerun spawn               start a local viewer and stream to it
    --rerun connect [URL]       stream to a running viewer (default rerun+http://127.0.0.1:9876/proxy)
    --rerun serve [PORT]        serve gRPC for remote viewers, on --rerun-bind (default 127.0.0.1)
    --rerun save FILE.rrd       write an .rrd file
    --rerun off                 no live telemetry (the session record and flight recorder remain)

Rerun's own server binds 0.0.0.0 by default; exort never inherits that: ``serve`` binds ``--rerun-bind``,
whose default is the loopback address. Without ``--rerun``, ``exort run`` saves ``telemetry.rrd`` in the
session folder and also spawns a viewer when a display is available (``default_sinks``).

Rerun is imported only by ``open_recording``, so adding the options to a parser stays cheap.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hal.errors import ConfigError

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

KINDS = ("spawn", "connect", "serve", "save", "off")
DEFAULT_BIND = "127.0.0.1"
DEFAULT_PORT = 9876
DEFAULT_URL = f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"
SESSION_RRD = "telemetry.rrd"


@dataclass(frozen=True, slots=True)
class SinkSpec:
    """One sink: ``kind`` in ``KINDS`` and its argument (URL, port as text, or file path; "" if none)."""

    kind: str
    arg: str = ""

    def __str__(self) -> str:
        return f"{self.kind} {self.arg}".strip()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--rerun`` (repeatable) and ``--rerun-bind`` to a command's parser."""
    parser.add_argument(
        "--rerun", action="append", nargs="+", metavar="SINK", default=None,
        help="telemetry sink, repeatable: spawn | connect [URL] | serve [PORT] | save FILE.rrd | off "
             f"(default: save {SESSION_RRD} in the session folder, plus spawn when a display is available)",
    )
    parser.add_argument(
        "--rerun-bind", default=DEFAULT_BIND, metavar="ADDR",
        help=f"address that 'serve' listens on (default {DEFAULT_BIND}; 0.0.0.0 exposes it to the network)",
    )


def parse_sinks(values: list[list[str]] | None) -> list[SinkSpec] | None:
    """The sinks of repeated ``--rerun`` options; None when the option was not given (use the default).

    Raises:
        ConfigError: an unknown kind, a missing or extra argument, a bad port, or ``off`` combined
            with another sink.
    """
    if values is None:
        return None
    specs: list[SinkSpec] = []
    for words in values:
        kind, args = words[0], words[1:]
        if kind not in KINDS:
            raise ConfigError(f"--rerun {kind}: unknown sink; use one of {', '.join(KINDS)}")
        allowed = {"spawn": (0, 0), "off": (0, 0), "connect": (0, 1), "serve": (0, 1), "save": (1, 1)}[kind]
        if not allowed[0] <= len(args) <= allowed[1]:
            need = {"save": "a FILE.rrd", "spawn": "no argument", "off": "no argument",
                    "connect": "at most a URL", "serve": "at most a PORT"}[kind]
            raise ConfigError(f"--rerun {' '.join(words)}: '{kind}' takes {need}")
        arg = args[0] if args else ""
        if kind == "serve" and arg and not (arg.isdigit() and 0 < int(arg) < 65536):
            raise ConfigError(f"--rerun serve {arg}: the port must be a number from 1 to 65535")
        if kind == "save" and not arg.endswith(".rrd"):
            raise ConfigError(f"--rerun save {arg}: the file name must end in .rrd")
        specs.append(SinkSpec(kind, arg))
    if any(s.kind == "off" for s in specs) and len(specs) > 1:
        raise ConfigError("--rerun off cannot be combined with other sinks")
    if len(set(specs)) != len(specs):
        raise ConfigError("--rerun: the same sink is given twice")
    return [s for s in specs if s.kind != "off"]


def viewer_executable() -> str | None:
    """The ``rerun`` viewer executable: beside this Python (the venv's), else on PATH; None if neither."""
    beside = Path(sys.executable).parent / "rerun"
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("rerun")


def has_display() -> bool:
    """True when an X11 or Wayland display is set."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def display_available() -> bool:
    """True when a viewer could open a window here (a display and the ``rerun`` executable)."""
    return has_display() and viewer_executable() is not None


def default_sinks(session_dir: Path, *, display: bool | None = None) -> list[SinkSpec]:
    """``exort run``'s default: save into the session folder, plus spawn when a display is available."""
    specs = [SinkSpec("save", str(Path(session_dir) / SESSION_RRD))]
    if display_available() if display is None else display:
        specs.append(SinkSpec("spawn"))
    return specs


def open_recording(
    specs: list[SinkSpec],
    *,
    blueprint: rrb.Blueprint | None,
    recording_id: str,
    application_id: str = "exort",
    bind: str = DEFAULT_BIND,
) -> rr.RecordingStream | None:
    """A recording stream sending to every sink in ``specs`` (None when there are none).

    The blueprint is the default blueprint of every sink (it is stored in saved files too).

    Raises:
        ConfigError: a save directory that does not exist; spawn without a display or viewer.
    """
    if not specs:
        return None
    import rerun as rr

    # the writer sends ready-made column batches: Rerun's own re-batching would only double the CPU cost
    rec = rr.RecordingStream(application_id, recording_id=recording_id, batcher_config=rr.ChunkBatcherConfig.NEVER())
    sinks: list[rr.GrpcSink | rr.GrpcServerSink | rr.FileSink] = []
    urls: set[str] = set()  # spawn and connect to the same viewer are one sink
    for s in specs:
        if s.kind == "save":
            path = Path(s.arg)
            if not path.parent.is_dir():
                raise ConfigError(f"--rerun save {s.arg}: folder {path.parent} does not exist")
            sinks.append(rr.FileSink(str(path)))
        elif s.kind == "connect" and (s.arg or DEFAULT_URL) not in urls:
            urls.add(s.arg or DEFAULT_URL)
            sinks.append(rr.GrpcSink(s.arg or DEFAULT_URL))
        elif s.kind == "serve":
            sinks.append(rr.GrpcServerSink(bind_ip=bind, port=int(s.arg or DEFAULT_PORT)))
        elif s.kind == "spawn":
            exe = viewer_executable()
            if not has_display() or exe is None:
                raise ConfigError("--rerun spawn: " + ("no display (DISPLAY and WAYLAND_DISPLAY are unset)"
                                  if not has_display() else "the rerun viewer executable is not installed")
                                  + "; use --rerun serve (then connect a viewer to it) or --rerun save FILE.rrd")
            rr.spawn(port=DEFAULT_PORT, connect=False, executable_path=exe, recording=rec)
            if DEFAULT_URL not in urls:
                urls.add(DEFAULT_URL)
                sinks.append(rr.GrpcSink(DEFAULT_URL))
    rec.set_sinks(*sinks, default_blueprint=blueprint)
    return rec
