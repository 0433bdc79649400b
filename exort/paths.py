"""Where exort finds its shipped configuration: the ``configs`` tree inside the ``exort`` package.

The tree ships as package data and is found through ``importlib.resources``, so the same names work
in a source checkout (``pip install -e``: ``exort/configs/`` in the repository) and in an installed
wheel (``site-packages/exort/configs/``). Users name a shipped config by its bare name
(``paper_s1``) or by its path in the tree (``configs/scenarios/paper_s1.yaml``); see ``resolve``.
The CAN drives' EDS files are the driver's own data (``drivers.can_motor.config.EDS_DIR``).
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

from hal.errors import ConfigError

#: the first component of a path that names a file in the shipped tree (``configs/robot/exo5.yaml``)
CONFIG_PREFIX = "configs"


def package_dir(package: str) -> Path:
    """The folder of an installed package, as a file-system path (Pinocchio and canopen open files by
    name, so a zipped install cannot serve them)."""
    folder = files(package)
    if not isinstance(folder, Path):
        raise ImportError(f"{package} is not installed as files on disk ({folder!r}): reinstall it with pip")
    return folder


PACKAGE_DIR = package_dir("exort")
CONFIG_DIR = PACKAGE_DIR / CONFIG_PREFIX
DEFAULT_ROBOT = CONFIG_DIR / "robot" / "exo5.yaml"


def shipped_path(path: str | Path) -> Path | None:
    """The shipped file that a relative ``configs/<kind>/<file>`` names, when it exists (else None). The
    text must start with ``configs/`` itself (``./configs/...`` is a path from the current folder) and
    stay inside the tree (no ``..``)."""
    parts = os.fspath(path).replace(os.sep, "/").split("/")
    if len(parts) < 2 or parts[0] != CONFIG_PREFIX or ".." in parts:
        return None
    candidate = CONFIG_DIR.joinpath(*parts[1:])
    return candidate if candidate.is_file() else None


def resolve(path: str | Path, kind: str, suffix: str = ".yaml") -> Path:
    """A config path: as given if it exists; else ``configs/<kind>/<file>`` (the shipped tree's own
    path, e.g. from a README command run outside the repository) is the shipped file; else, for a bare
    name (``elbow_forearm`` or ``elbow_forearm.yaml``, no directory, not even ``./``),
    ``configs/<kind>/<name><suffix>`` when that exists. Any other path with a directory that does not
    exist is returned as given (for the caller's "no such file"): never a shipped file that happens to
    have the same name."""
    p = Path(path)
    if p.exists():
        return p
    if (in_tree := shipped_path(path)) is not None:
        return in_tree
    if os.path.dirname(os.fspath(path)):  # the text as given: Path('./x') drops the './'
        return p
    candidate = CONFIG_DIR / kind / (p.name if p.suffix else p.name + suffix)
    return candidate if candidate.exists() else p


def shipped(kind: str) -> list[str]:
    """Names of the shipped configs of one kind (``configs/<kind>/*.yaml``), sorted."""
    return sorted(p.stem for p in (CONFIG_DIR / kind).glob("*.yaml"))


def find_config(path: str | Path, kind: str, missing: str, *, name_file: bool = True) -> Path:
    """``resolve`` a config that must exist; otherwise a ConfigError ``"<missing>; shipped <kind>: a, b"``
    (naming the file asked for unless ``name_file`` is False)."""
    p = resolve(path, kind)
    if not p.is_file():
        raise ConfigError(f"{missing}; shipped {kind}: {', '.join(shipped(kind))}",
                          file=(str(path) or "''") if name_file else None)  # '' names an empty argument
    return p
