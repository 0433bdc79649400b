"""The disk space a session's record needs, checked against the free space before anything is written.

The record (``exort.records.record``) appends one row of little-endian float64 values per control cycle
to ``cycles.f64``: ``8 × len(loop_layout(joints).labels())`` bytes a cycle (the controller's ``diag.*``
columns come on top, so the figure is a lower bound). A session runs its planned duration plus the
approach to its first posture and the stop, which ``MARGIN_S`` covers; ``meta.json``, ``events.jsonl``
and ``summary.json`` are small beside it (``FIXED_BYTES``). ``check_record_space`` refuses a session
whose record would not fit in the free space of the disk that would hold the record folder (its nearest
existing ancestor), naming how much it needs and how much there is. Units: bytes, s, Hz. Start-up only.
"""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Sequence
from pathlib import Path

from exort.records.record import DTYPE
from exort.telemetry.ring import loop_layout
from hal.errors import ConfigError

MARGIN_S = 60.0  # the approach to the first posture and the stop, beyond the planned duration [s]
FIXED_BYTES = 1 << 20  # meta.json, events.jsonl, summary.json [bytes]


def row_bytes(joint_names: Sequence[str]) -> int:
    """Bytes of one record row for these joints (without the controller's diagnostic columns)."""
    return DTYPE.itemsize * len(loop_layout(joint_names).labels())


def record_bytes(duration_s: float, rate_hz: float, joint_names: Sequence[str]) -> int:
    """Bytes of the record of a session planned to take ``duration_s`` at ``rate_hz``."""
    cycles = math.ceil((duration_s + MARGIN_S) * rate_hz)
    return cycles * row_bytes(joint_names) + FIXED_BYTES


def free_space(folder: Path) -> int:
    """Free bytes (for this user) on the disk of ``folder``, or of its nearest existing ancestor."""
    existing = Path(os.path.abspath(folder))
    while not existing.exists() and existing.parent != existing:
        existing = existing.parent
    return shutil.disk_usage(existing).free


def check_record_space(folder: Path, duration_s: float, rate_hz: float, joint_names: Sequence[str],
                       *, free: int | None = None) -> None:
    """Refuse a record that would not fit in ``free`` bytes (None: ``free_space(folder)``).

    Raises:
        ConfigError: naming the folder, the bytes needed (cycles × row) and the bytes free.
    """
    need = record_bytes(duration_s, rate_hz, joint_names)
    have = free_space(folder) if free is None else free
    if need > have:
        raise ConfigError(
            f"record {folder}: the session ({duration_s:.0f} s at {rate_hz:g} Hz, {row_bytes(joint_names)} bytes a "
            f"cycle) needs {_size(need)} of disk, but only {_size(have)} is free there")


def _size(n: int) -> str:
    """``n`` bytes in binary units: ``12.3 GiB``."""
    if n < 1024:
        return f"{n} B"
    exponent = min(int(math.log(n, 1024)), 4)
    return f"{n / 1024**exponent:.3g} {('KiB', 'MiB', 'GiB', 'TiB')[exponent - 1]}"
