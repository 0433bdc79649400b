"""Checks the subcommands share, made before any work starts (not a subcommand itself).

An output path that cannot be written, a count out of range, an address that is not one or a port that
cannot be listened on is refused as one ``ConfigError`` line naming the option and the value, so that
nothing is computed for minutes and then lost at the end, and nothing is started (no record, no shared
memory, no child process) before every option is known to be good. Whether a folder accepts new files
is tried, not guessed from its mode bits (root passes ``os.access`` on ``/proc`` and read-only mounts):
an empty probe folder is made and removed at once.
"""

from __future__ import annotations

import ipaddress
import math
import os
import socket
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hal.errors import ConfigError

if TYPE_CHECKING:
    from exort.research.executors import ExecutorSpec

MAX_WORKERS = 1024  # parallel processes of exort sweep and exort tune (their default: the cores, at most this)


def check_number(option: str, value: float, lo: float, hi: float = math.inf) -> None:
    """Refuse ``value`` of ``option`` unless it is a finite number in [lo, hi]."""
    if not (math.isfinite(value) and lo <= value <= hi):
        limit = f">= {lo:g}" if hi == math.inf else f"in [{lo:g}, {hi:g}]"
        shown = str(value) if isinstance(value, int) else f"{value:g}"
        raise ConfigError(f"{option} {shown}: must be {'' if math.isfinite(value) else 'finite and '}{limit}")


def controller_list(option: str, text: str | None, default: list[str]) -> list[str]:
    """The names of a comma-separated ``option`` (``default`` when not given; an empty list is refused)."""
    if text is None:
        return default
    names = [c.strip() for c in text.split(",")]
    if not any(names):
        raise ConfigError(f"{option} {text!r}: no controller names; give a comma-separated list, e.g. pd_gravity,smc")
    if "" in names:
        raise ConfigError(f"{option} {text!r}: name {names.index('') + 1} of the list is empty")
    return names


def check_output_dir(option: str, path: Path | None) -> None:
    """``path`` of ``option`` is a folder the command creates (with its parents) or writes into."""
    if path is None:
        return
    if os.path.lexists(path) and not path.is_dir():
        raise ConfigError(f"{option} {path}: exists and is not a folder")
    _creatable(option, path, path)


def check_output_file(option: str, path: Path | None, *, make_parents: bool = False,
                      created: Path | None = None) -> None:
    """``path`` of ``option`` is a file the command writes. Its folder must exist, unless ``make_parents``
    (the command creates it) or it is ``created``, a folder the command creates before it writes the file."""
    if path is None:
        return
    if path.is_dir():
        raise ConfigError(f"{option} {path}: is a folder; give a file name")
    folder = path.parent
    if not folder.is_dir() and not make_parents and folder != created:
        what = "is not a folder" if os.path.lexists(folder) else "does not exist"
        raise ConfigError(f"{option} {path}: folder {folder} {what}")
    _creatable(option, path, folder)


def _creatable(option: str, path: Path, folder: Path) -> None:
    """``folder`` exists as a writable folder, or can be made in its nearest existing ancestor."""
    ancestor = folder
    while not os.path.lexists(ancestor) and ancestor.parent != ancestor:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError(f"{option} {path}: {ancestor} exists and is not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".exort-probe-", dir=ancestor))
    except OSError as exc:
        raise ConfigError(f"{option} {path}: folder {ancestor} does not take new files ({exc.strerror})") from None


def check_address(option: str, text: str) -> str:
    """``text`` of ``option`` is an IPv4 or IPv6 address (as the listener binds it: no host names)."""
    try:
        return str(ipaddress.ip_address(text))
    except ValueError:
        raise ConfigError(f"{option} {text!r}: not an IP address (e.g. 127.0.0.1, 0.0.0.0 or ::1)") from None


def check_listen(option: str, host: str, port: int) -> None:
    """Something can listen on ``host``:``port`` (port 0: the address is this machine's); tried by binding."""
    family = socket.AF_INET6 if ipaddress.ip_address(host).version == 6 else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as exc:
            where = f"{host}:{port}" if port else host
            raise ConfigError(f"{option}: cannot listen on {where} ({exc.strerror})") from None


def add_executor_options(p: Any, what: str) -> None:
    """``--workers`` (``what`` at once; default all cores) and ``--executor``/``--cluster`` on a parser
    (``sweep``, ``compare``, ``tune``); ``executor_of`` reads them."""
    from exort.research.executors import add_executor_arguments

    p.add_argument("--workers", type=int, default=min(os.cpu_count() or 1, MAX_WORKERS),
                   help=f"{what} at once (default: all cores, at most {MAX_WORKERS})")
    add_executor_arguments(p)


def executor_of(args: Any) -> ExecutorSpec:
    """The executor ``add_executor_options`` asked for, ``--workers`` checked."""
    from exort.research.executors import ExecutorSpec

    check_number("--workers", args.workers, 1, MAX_WORKERS)
    return ExecutorSpec(args.executor, args.workers, args.cluster)
