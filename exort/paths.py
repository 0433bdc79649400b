"""Where exort finds its shipped configuration (the repository's ``configs/``)."""

from __future__ import annotations

import os
from pathlib import Path

from hal.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent
CONFIG_DIR = ROOT / "configs"
DEFAULT_ROBOT = CONFIG_DIR / "robot" / "exo5.yaml"


def resolve(path: str | Path, kind: str, suffix: str = ".yaml") -> Path:
    """A config path: as given if it exists; else, for a bare name (``elbow_forearm`` or
    ``elbow_forearm.yaml``, no directory, not even ``./``), ``configs/<kind>/<name><suffix>`` when that
    exists. A path with a directory that does not exist is returned as given (for the caller's "no such
    file"): never a shipped file that happens to have the same name."""
    p = Path(path)
    if p.exists() or os.path.dirname(os.fspath(path)):  # the text as given: Path('./x') drops the './'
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
