"""The session record's folder: created exclusively, so that two runs never write into one record.

``exort run`` names its record folder ``runs/<session>-<started>`` (``started``: ``%Y%m%d-%H%M%S``), so two
runs started in the same second would get the same name. ``new_record_folder`` creates the folder with one
``mkdir`` (atomic: of two processes or threads creating the same name, exactly one succeeds) and, when the
name is taken, tries ``<name>-2``, ``<name>-3``, ... A folder given by the user (``--out``) may exist; it
must not hold a record (``record.check_not_a_record``), and ``RecordWriter.start`` claims it by creating
the table ``cycles.f64`` with ``O_EXCL``, which of two concurrent writers only one can do: an existing
record is never opened for writing, so never truncated.

Nothing here runs in the control cycle: the folder is made once, before the session starts.
"""

from __future__ import annotations

from pathlib import Path

from hal.errors import ConfigError

#: ``<name>-2`` .. ``<name>-<MAX_SUFFIX>`` are tried before ``new_record_folder`` gives up
MAX_SUFFIX = 1000


def new_record_folder(base: Path, name: str) -> Path:
    """Create ``base/name`` (or, if taken, the first free ``base/name-<k>``, k >= 2) and return it.

    Raises:
        ConfigError: ``base`` cannot be created, or every name up to ``<name>-<MAX_SUFFIX>`` is taken.
    """
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the records folder: {exc.strerror}", file=str(base)) from None
    for k in range(1, MAX_SUFFIX + 1):
        path = base / (name if k == 1 else f"{name}-{k}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path
    raise ConfigError(f"record folders {name} to {name}-{MAX_SUFFIX} exist already; clear some", file=str(base))
