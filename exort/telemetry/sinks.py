"""Where a live recording goes: the ``--rerun`` sinks of ``exort run``, in any combination.

``--rerun`` is repeatable; each use is one sink::

    --rerun spawn               start a local viewer (its server on --rerun-bind) and stream to it
    --rerun connect [URL]       stream to a running viewer (default rerun+http://127.0.0.1:9876/proxy)
    --rerun serve [PORT]        serve gRPC for remote viewers, on --rerun-bind (default 127.0.0.1)
    --rerun save FILE.rrd       write an .rrd file
    --rerun off                 no live telemetry (the session record and flight recorder remain)

Rerun's own server binds 0.0.0.0 by default; exort never inherits that: ``serve`` and the viewer that
``spawn`` starts bind ``--rerun-bind``, whose default is the loopback address. Without ``--rerun``,
``exort run`` saves ``telemetry.rrd`` in the session folder and also spawns a viewer when a display is
available (``default_sinks``).

Rerun is imported only by ``open_recording``, so adding the options to a parser stays cheap.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import time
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
SPAWN_TIMEOUT_S = 30.0  # a viewer starts in about a second; much longer on a loaded machine


@dataclass(frozen=True, slots=True)
class SinkSpec:
    """One sink: ``kind`` in ``KINDS`` and its argument (URL, port as text, or file path; "" if none)."""

    kind: str
    arg: str = ""

    def __str__(self) -> str:
        return f"{self.kind} {self.arg}".strip()


#: the plotted signals' default rate in a recording [Hz]: a 1 kHz session then writes about a tenth of the rows
DEFAULT_RERUN_RATE_HZ = 100.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--rerun`` (repeatable), ``--rerun-rate`` and ``--rerun-bind`` to a command's parser."""
    parser.add_argument(
        "--rerun", action="append", nargs="+", metavar="SINK", default=None,
        help="telemetry sink, repeatable: spawn | connect [URL] | serve [PORT] | save FILE.rrd | off "
             f"(default: save {SESSION_RRD} in the session folder, plus spawn when a display is available)",
    )
    parser.add_argument(
        "--rerun-rate", type=float, default=DEFAULT_RERUN_RATE_HZ, metavar="HZ",
        help=f"rate of the plotted signals in the recording [Hz] (default {DEFAULT_RERUN_RATE_HZ:g}; 0: every "
             "cycle). Events and state changes keep every cycle",
    )
    parser.add_argument(
        "--rerun-bind", default=DEFAULT_BIND, metavar="ADDR",
        help=f"address that 'serve' and a spawned viewer listen on (default {DEFAULT_BIND}; 0.0.0.0 exposes "
             "them to the network)",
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


def _accepts(host: str, port: int) -> bool:
    """True when something accepts TCP connections on host:port."""
    try:
        with socket.create_connection((host, port), timeout=0.5):
            return True
    except OSError:
        return False


def spawn_viewer(exe: str, port: int, bind: str = DEFAULT_BIND, *, timeout_s: float = SPAWN_TIMEOUT_S) -> str:
    """Start the viewer ``exe`` listening on ``bind``:``port`` (unless one listens there already), wait until it
    accepts connections, and return the URL to stream to.

    Like ``rr.spawn``, but the viewer's gRPC server binds ``bind`` (``rr.spawn`` leaves Rerun's default,
    0.0.0.0: the live stream would be open to the network). The viewer is detached: it outlives the run.

    Raises:
        ConfigError: the viewer exited, or did not listen within ``timeout_s``.
    """
    host = "127.0.0.1" if bind in ("0.0.0.0", "::", "") else bind
    url = f"rerun+http://{host}:{port}/proxy"
    if _accepts(host, port):  # a viewer is running already: stream to it
        return url
    proc = subprocess.Popen(
        [exe, "--bind", bind, "--port", str(port), "--expect-data-soon", "--memory-limit", "75%"],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        env={**os.environ, "RERUN_APP_ONLY": "true"},  # what rr.spawn sets: no analytics prompt in the viewer
        start_new_session=True,  # Ctrl-C of the run does not close it
    )
    deadline = time.monotonic() + timeout_s
    while not _accepts(host, port):
        if proc.poll() is not None:
            raise ConfigError(f"--rerun spawn: the viewer {exe} exited with code {proc.returncode} before it listened "
                              f"on {host}:{port}; use --rerun serve or --rerun save FILE.rrd")
        if time.monotonic() > deadline:
            raise ConfigError(f"--rerun spawn: the viewer {exe} did not listen on {host}:{port} within {timeout_s:g} s")
        time.sleep(0.1)
    return url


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
    viewer_port: int = DEFAULT_PORT,
) -> rr.RecordingStream | None:
    """A recording stream sending to every sink in ``specs`` (None when there are none).

    The blueprint is the default blueprint of every sink (it is stored in saved files too). ``serve`` and
    the viewer that ``spawn`` starts (on ``viewer_port``) listen on ``bind``.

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
            url = spawn_viewer(exe, viewer_port, bind)
            if url not in urls:
                urls.add(url)
                sinks.append(rr.GrpcSink(url))
    rec.set_sinks(*sinks, default_blueprint=blueprint)
    return rec
