"""Checks the subcommands share, made before any work starts (not a subcommand itself).

An output path that cannot be written, or a count out of range, is refused as one ``ConfigError`` line
naming the option and the value, so that nothing is computed for minutes and then lost at the end.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from hal.errors import ConfigError


def check_number(option: str, value: float, lo: float, hi: float = math.inf) -> None:
    """Refuse ``value`` of ``option`` unless it is a finite number in [lo, hi]."""
    if not (math.isfinite(value) and lo <= value <= hi):
        limit = f">= {lo:g}" if hi == math.inf else f"in [{lo:g}, {hi:g}]"
        raise ConfigError(f"{option} {value:g}: must be {'' if math.isfinite(value) else 'finite and '}{limit}")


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
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {path}: folder {ancestor} is not writable")
