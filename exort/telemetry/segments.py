"""The shared-memory segments of the telemetry rings: their names, mapping, removal, and stale ones.

A ``Ring`` lives in a file of ``SHM_DIR`` (POSIX shared memory) called ``<prefix>-<pid>-<12 hex>``: the
prefix is ``exort-ring`` (or ``$EXORT_SHM_PREFIX``: runs under another prefix never see each other's
segments, as the test suite's do not), ``pid`` the process that created it, which owns and removes it.
It is freed on every path: the owner's ``Ring`` unlinks it when collected or at exit (also after an
exception); the resource tracker when the owner alone is killed; an orphaned writer process
(``telemetry.child``) once it has drained it, when its whole process group was killed. What none of them
could free (every process killed at once: a cgroup's SIGKILL, a power cut of the tmpfs' users) is removed
by ``remove_stale_segments`` at the next ring's creation, with one line on stderr per segment; a segment
whose owner still runs is never touched (a reused pid keeps a stale segment until that process ends).

Sizes in bytes. Nothing here runs in the control cycle (start-up and shut-down only).
"""

from __future__ import annotations

import contextlib
import mmap
import os
import re
import secrets
import signal
import sys
from multiprocessing import resource_tracker

from hal.errors import ConfigError, HalError

#: where POSIX shared memory lives (Linux); ring segments are files there
SHM_DIR = "/dev/shm"
#: the environment variable that sets the segments' name prefix, and its default
PREFIX_ENV = "EXORT_SHM_PREFIX"
DEFAULT_PREFIX = "exort-ring"
_PREFIX_CHARS = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


def prefix() -> str:
    """The segments' name prefix (``$EXORT_SHM_PREFIX``, default ``exort-ring``).

    Raises:
        ConfigError: the variable holds characters other than letters, digits, ``_.-``, or over 64.
    """
    value = os.environ.get(PREFIX_ENV, DEFAULT_PREFIX)
    if not _PREFIX_CHARS.match(value):
        raise ConfigError(f"{PREFIX_ENV}={value!r}: use 1 to 64 letters, digits, '_', '.' or '-'")
    return value


def new_name() -> str:
    """A fresh segment name owned by this process."""
    return f"{prefix()}-{os.getpid()}-{secrets.token_hex(6)}"


def owner_of(name: str) -> int | None:
    """The pid in a segment name of the current prefix (None: not a ring segment of this prefix)."""
    m = re.fullmatch(re.escape(prefix()) + r"-(\d+)-[0-9a-f]{12}", name)
    return int(m[1]) if m else None


def segments() -> list[str]:
    """The names of this prefix's ring segments in ``SHM_DIR``, sorted."""
    try:
        names = os.listdir(SHM_DIR)
    except FileNotFoundError:
        return []
    return sorted(n for n in names if owner_of(n) is not None)


def is_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def map_segment(name: str, size: int, *, create: bool) -> mmap.mmap:
    """Map the segment ``name`` of ``size`` bytes (created, zeroed, when ``create``).

    Raises:
        HalError: on creation, ``SHM_DIR`` does not exist or has no room for the segment. The space is
            reserved here (``posix_fallocate``), so that a full tmpfs fails at start-up with this message
            rather than with SIGBUS at the first touch of a page.
    """
    path = os.path.join(SHM_DIR, name)
    flags = os.O_RDWR | (os.O_CREAT | os.O_EXCL if create else 0)
    try:
        fd = os.open(path, flags, 0o600)
    except FileNotFoundError:
        if create and not os.path.isdir(SHM_DIR):
            raise HalError(
                f"cannot create the telemetry ring: {SHM_DIR} does not exist (POSIX shared memory; mount a tmpfs "
                f"there, e.g. mount -t tmpfs -o mode=1777 tmpfs {SHM_DIR})"
            ) from None
        raise
    try:
        if create:
            try:
                os.posix_fallocate(fd, 0, size)
            except OSError as exc:
                os.unlink(path)
                raise HalError(
                    f"cannot reserve {size / 2**20:.1f} MiB for the telemetry ring in {SHM_DIR}: {exc.strerror} "
                    "(free space there or enlarge it, e.g. docker run --shm-size=256m)"
                ) from None
        return mmap.mmap(fd, size)
    finally:
        os.close(fd)  # the mapping keeps the segment


def track(name: str) -> None:
    """Have the resource tracker unlink ``name`` if this process is killed alone. The tracker is started
    with SIGHUP blocked, so that a hang-up of the terminal's process group does not end it."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGHUP})
    try:
        resource_tracker.register("/" + name, "shared_memory")
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def unlink_segment(name: str, *, tracked: bool) -> None:
    """Remove the segment's name (mappings stay valid until unmapped); ``tracked``: tell the tracker."""
    with contextlib.suppress(FileNotFoundError):
        os.unlink(os.path.join(SHM_DIR, name))
    if tracked:
        resource_tracker.unregister("/" + name, "shared_memory")


def remove_stale_segments() -> list[str]:
    """Remove the segments of this prefix whose owner process is gone, saying so on stderr; their names."""
    removed = []
    for name in segments():
        pid = owner_of(name)
        if pid is None or pid == os.getpid() or is_alive(pid):
            continue
        path = os.path.join(SHM_DIR, name)
        try:
            size = os.stat(path).st_size
            os.unlink(path)
        except FileNotFoundError:  # removed meanwhile by its orphaned writers or another session
            continue
        removed.append(name)
        print(f"exort: removed {path} ({size / 2**20:.1f} MiB), the telemetry ring of a session whose "
              f"process {pid} ended without freeing it", file=sys.stderr)
    return removed
