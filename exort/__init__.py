"""exort: a real-time control runtime for a 5-DOF upper-limb rehabilitation exoskeleton."""

from __future__ import annotations


def distribution_version() -> str:
    """The installed distribution's version (pyproject.toml's ``version``, read from its metadata)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("exort")
    except PackageNotFoundError:  # imported from a source tree that was never installed
        return "unknown (not installed)"


def __getattr__(name: str) -> str:
    if name == "__version__":
        return distribution_version()
    raise AttributeError(f"module 'exort' has no attribute {name!r}")
