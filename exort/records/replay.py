"""Review a recorded session: read its folder, and turn it into a Rerun ``.rrd`` (``exort replay``).

A session folder (``exort.records.record``) holds the per-cycle table ``cycles.f64`` (raw float64 rows),
``meta.json`` (written at the start; its ``columns`` are ``SampleLayout.labels()``: ``q.elbow_flexion``
for per-joint channels, ``name[i]`` for other vectors, ``name`` for scalars), ``summary.json`` (written at
the end; absent after a crash) and the safety event log ``events.jsonl`` (JSON lines). ``read_recorded_session``
rebuilds the layout from the column labels, so a record is self-describing; ``replay`` feeds the rows through the same
``RerunLogger`` as the live writer, with the same default blueprint, so a replayed session looks like the
live one. A record cut short by a crash is read up to its last complete row (``exort.records.record``).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exort.paths import DEFAULT_ROBOT
from exort.progress import progress
from exort.records.record import META, SUMMARY, TABLE
from exort.telemetry.event_feed import EventLine, from_json
from exort.telemetry.ring import FloatArray, SampleLayout
from hal.errors import ConfigError

#: the files of a session folder (``exort.records.record.RecordWriter``; the event log of ``safety.events``)
EVENTS = "events.jsonl"
REPLAY_RRD = "replay.rrd"

_VECTOR = re.compile(r"^(?P<name>.+)\[(?P<i>\d+)\]$")


@dataclass
class RecordedSession:
    """A session folder's contents.

    Attributes:
        folder: the session folder.
        layout: the sample layout rebuilt from the column labels.
        rows: the per-cycle table, shape (cycles, layout.width).
        summary: ``meta.json`` updated with ``summary.json`` ({} if neither exists).
        events: the safety events (empty if there is no event log).
        table: the table file read.
        labels: the column labels of ``meta.json`` (one per column of ``rows``).
    """

    folder: Path
    layout: SampleLayout
    rows: FloatArray
    table: Path
    labels: list[str] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    events: list[EventLine] = field(default_factory=list)

    @property
    def exercise_names(self) -> tuple[str, ...]:
        """Exercise names by index, from the summary (``exercises``: names or objects with ``name``)."""
        out = []
        for ex in self.summary.get("exercises", []):
            out.append(str(ex.get("name", "")) if isinstance(ex, dict) else str(ex))
        return tuple(out)


def layout_from_labels(labels: list[str]) -> SampleLayout:
    """The layout of a record's column labels. Joint names are those of the ``q.<joint>`` columns.

    Raises:
        ConfigError: no ``q.<joint>`` columns, or a per-joint channel with a missing or misplaced joint.
    """
    joints = [lab[2:] for lab in labels if lab.startswith("q.")]
    if not joints:
        raise ConfigError("the record has no q.<joint> columns; is this an exort session record?")
    n = len(joints)
    channels: list[tuple[str, int, str, bool]] = []
    i = 0
    while i < len(labels):
        lab = labels[i]
        m = _VECTOR.match(lab)
        if m and m["i"] == "0":
            name = m["name"]
            width = 1
            while i + width < len(labels) and labels[i + width] == f"{name}[{width}]":
                width += 1
            channels.append((name, width, "", False))
            i += width
            continue
        if lab.endswith("." + joints[0]):
            name = lab[: -len(joints[0]) - 1]
            expected = [f"{name}.{j}" for j in joints]
            if labels[i : i + n] != expected:
                raise ConfigError(f"record columns: channel {name!r} does not have one column per joint {joints}")
            channels.append((name, n, "", True))
            i += n
            continue
        channels.append((lab, 1, "", False))
        i += 1
    return SampleLayout(channels, joints)


def _json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not valid JSON: {exc}", file=str(path)) from None
    return data if isinstance(data, dict) else {}


def read_recorded_session(folder: str | Path) -> RecordedSession:
    """Read a session folder (see the module docstring).

    Raises:
        ConfigError: the folder or its per-cycle table is missing or unreadable.
    """
    from exort.records.record import read_record

    folder = Path(folder)
    if not folder.is_dir():
        what = "is a file, not a session folder" if folder.exists() else "not found"
        raise ConfigError(f"session folder {folder} {what}")
    table = folder / TABLE
    if not table.is_file():
        raise ConfigError(f"no per-cycle record {TABLE} in {folder}; is it a session folder of exort run?")
    try:
        labels, rows = read_record(folder)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read the session record: {exc}", file=str(folder)) from None
    layout = layout_from_labels(labels)
    summary = {**_json(folder / META), **_json(folder / SUMMARY)}
    events: list[EventLine] = []
    if (folder / EVENTS).is_file():
        for line in (folder / EVENTS).read_text().splitlines():
            if line.strip():
                try:
                    events.append(from_json(json.loads(line)))
                except json.JSONDecodeError:
                    break  # a line cut by a crash: everything before it is kept
    return RecordedSession(folder, layout, rows, table, labels, summary, events)


def replay(folder: str | Path, out: str | Path | None = None, *, robot_urdf: str | Path | None = None,
           with_robot: bool = True) -> Path:
    """Write the session in ``folder`` as an .rrd (default ``<folder>/replay.rrd``); returns its path."""
    from exort.telemetry.rerun_writer import write_rrd
    from exort.telemetry.robot_view import RobotView

    rec = read_recorded_session(folder)
    path = Path(out) if out is not None else rec.folder / REPLAY_RRD
    if not path.parent.is_dir():
        raise ConfigError(f"output folder {path.parent} does not exist")
    robot = None
    if with_robot:
        urdf = Path(robot_urdf) if robot_urdf is not None else DEFAULT_ROBOT.parent / "exo5.urdf"
        robot = RobotView(urdf, rec.layout.joint_names)
    with progress(rec.rows.shape[0], f"replay {rec.folder.name}", unit=" cycles") as bar:
        write_rrd(path, rec.layout, rec.rows, recording_id=f"replay-{rec.folder.name}", robot=robot,
                  exercise_names=rec.exercise_names, events=rec.events, progress=bar.update_to)
    return path
