"""Where exort finds its shipped configuration (the repository's ``configs/``)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONFIG_DIR = ROOT / "configs"
DEFAULT_ROBOT = CONFIG_DIR / "robot" / "exo5.yaml"


def resolve(path: str | Path, kind: str, suffix: str = ".yaml") -> Path:
    """A config path: as given if it exists, else ``configs/<kind>/<path><suffix>`` (so names work)."""
    p = Path(path)
    if p.exists():
        return p
    candidate = CONFIG_DIR / kind / (p.name if p.suffix else p.name + suffix)
    return candidate if candidate.exists() else p
