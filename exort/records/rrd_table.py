"""A Rerun recording (``.rrd``) read back as an Arrow table, through Rerun's own dataframe API.

``read_rrd(path, contents, index)`` loads the file into a local Rerun server (bound to 127.0.0.1, on a
free port, stopped on return), selects the entities that match ``contents`` (Rerun's entity-path
filters: ``"/joints/elbow_flexion/**"``, ``"/**"`` for all) and returns one row per distinct value of
the timeline ``index`` (``time``, ``cycle``, or ``wall_time`` in real-time sessions). Each entity's
scalars are one list column named ``<entity>:Scalars:scalars``, in the order of its series labels
(``exort.telemetry.entities``: ``q [rad]``, ``q_d [rad]``, …); ``series_labels(path)`` gives them.

The table converts at no cost: ``.to_pandas()``, ``polars.from_arrow(table)``, or DuckDB's
``duckdb.sql("select ... from table")``. The plotted signals are decimated to the session's
``--rerun-rate``; the session record (``exort runs``) keeps every cycle.

Offline work. It needs Rerun's ``catalog`` extra (datafusion), installed with exort.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import rerun as rr
from rerun.chunk import RrdReader

from hal.errors import ConfigError

#: the timelines every exort recording has; ``wall_time`` only in real-time sessions
INDEXES = ("time", "cycle", "wall_time")


def read_rrd(path: str | Path, contents: str | list[str] = "/**", index: str = "time") -> pa.Table:
    """The rows of ``path`` on the timeline ``index``, for the entities matching ``contents``."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("no such Rerun recording", file=str(path))
    if index not in INDEXES:
        raise ConfigError(f"{index!r} is not a timeline of exort's recordings ({', '.join(INDEXES)})",
                          file=str(path), key="index")
    filters = [contents] if isinstance(contents, str) else list(contents)
    with rr.server.Server(host="127.0.0.1", datasets={path.stem: [str(path)]}) as server:
        dataset = server.client().get_dataset(path.stem)
        return dataset.filter_contents(filters).reader(index=index).to_arrow_table()


def series_labels(path: str | Path) -> dict[str, list[str]]:
    """The series labels of each scalar entity in ``path`` (its static ``SeriesLines`` names)."""
    labels: dict[str, list[str]] = {}
    for chunk in RrdReader(Path(path)).stream():
        if not chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if "SeriesLines:names" in batch.schema.names:
            labels[chunk.entity_path] = [str(n) for n in batch.column("SeriesLines:names")[0].as_py()]
    return labels
