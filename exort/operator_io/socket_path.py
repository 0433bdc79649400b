"""Where the control socket lives and who may use it: its default path and the owner-only checks.

The socket is ``$XDG_RUNTIME_DIR/exort/ctl.sock`` (or ``/tmp/exort-<uid>/ctl.sock``), in a folder of mode
0700 owned by the user (created, never its parents; a wider or foreign one is refused, not "fixed").
``check_socket_path`` refuses, before a session starts, a path the server could not serve, with one
``ConfigError`` line naming the option and the path. Start-up only; never in the control cycle.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from hal.errors import ConfigError, HalError

_SUN_PATH_MAX = 108  # bytes of sockaddr_un.sun_path on Linux, the terminating NUL included


def default_socket_path() -> Path:
    """``$XDG_RUNTIME_DIR/exort/ctl.sock`` when that directory exists, else ``/tmp/exort-<uid>/ctl.sock``."""
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    base = Path(runtime) / "exort" if runtime and Path(runtime).is_dir() else Path(f"/tmp/exort-{os.getuid()}")
    return base / "ctl.sock"


def secure_directory(directory: Path, create: bool = True) -> None:
    """Create ``directory`` with mode 0700 (``create``; never its parents), or check that it is ours and
    not open to others."""
    if create:
        try:
            directory.mkdir(mode=0o700, parents=False, exist_ok=True)
        except FileNotFoundError:
            raise HalError(f"control socket directory {directory}: {directory.parent} does not exist") from None
    elif not os.path.lexists(directory):
        raise HalError(f"control socket directory {directory} does not exist (it is not created for a given path)")
    st = directory.lstat()
    if not stat.S_ISDIR(st.st_mode):
        raise HalError(f"control socket directory {directory} is not a directory")
    if st.st_uid != os.getuid():
        raise HalError(f"control socket directory {directory} belongs to uid {st.st_uid}, not to you")
    if st.st_mode & 0o077:
        raise HalError(
            f"control socket directory {directory} has mode {stat.S_IMODE(st.st_mode):04o}; it must be 0700 "
            f"(chmod 700 {directory})"
        )


def check_socket_path(path: Path, label: str = "control socket") -> None:
    """Refuse, before a session starts, a socket path that ``ControlServer(path, create_directory=False)``
    could not serve: too long for a Unix socket, its folder missing (it is not created), not a directory, not
    ours or open to others, or the path taken by something that is not a socket.

    Raises:
        ConfigError: names ``label`` (e.g. the CLI option) and the path.
    """
    limit = _SUN_PATH_MAX - 1
    if len(os.fsencode(path)) > limit:
        raise ConfigError(f"{label} {path}: {len(os.fsencode(path))} bytes is longer than a Unix socket path "
                          f"may be ({limit} bytes)")
    folder = path.parent
    if not folder.is_dir():
        what = "is not a folder" if os.path.lexists(folder) else "does not exist (it is not created)"
        raise ConfigError(f"{label} {path}: folder {folder} {what}")
    if os.path.lexists(path) and not stat.S_ISSOCK(path.lstat().st_mode):
        raise ConfigError(f"{label} {path}: exists and is not a socket")
    try:
        secure_directory(folder, create=False)
    except HalError as exc:
        raise ConfigError(f"{label} {path}: {exc}") from None
