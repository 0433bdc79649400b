"""Where each telemetry channel goes in a Rerun recording: entity paths and signal groups.

One entity per *signal group* (never one per scalar: each ``send_columns`` call costs on the order of
100 µs, so the number of entities, not the number of scalars, sets the writer's cost). The plan is
derived from a ``SampleLayout`` (``exort.telemetry.ring``), so the live writer, the flight recorder and
``exort replay`` produce the same paths, and the blueprint shows exactly the groups that exist.

Entity tree (``<j>`` is a joint name, ``<key>`` a controller diagnostic)::

    joints/<j>/position    q, q_d            [rad]
    joints/<j>/position_deg  q, q_d          [°] (what a clinician reads)
    joints/<j>/velocity    dq, dq_d          [rad/s]
    joints/<j>/error       e = q - q_d       [rad]
    joints/<j>/torque      tau, tau_ctrl, tau_meas, -limit, +limit   [N·m]
    joints/<j>/interaction tau_int, the person's torque on the joint (sensor or estimate)  [N·m]
    controller/<key>       diag.<key>, one series per joint (s, σ, K̂₁, K̂₂, ...)
    timing/cycle           period, lateness  [µs]
    timing/compute         compute time per phase [µs]
    timing/overruns        overruns so far
    session/progress       exercise index, repetition index
    can/stats              the CAN driver's cycle counters, polled once per writer tick (CAN only)
    log/state              run-state changes, and rows the writer dropped (TextLog with levels)
    log/events             safety events (TextLog with levels)
    log/session            exercise / repetition changes (TextLog)
    log/joints             per-joint status-flag changes (TextLog)
    robot_measured, robot_desired   the 3D view (see ``robot_view``; the URDF loader takes a
                           single path part as prefix)

Timelines: ``time`` (the loop's ``t`` channel, a duration in s), ``cycle`` (a sequence) and, in real time,
``wall_time`` (the date and time of each sample, from its monotonic stamp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exort.telemetry.ring import PHASES, SampleLayout

TIME = "time"
CYCLE = "cycle"
WALL_TIME = "wall_time"

LOG_STATE = "log/state"
LOG_EVENTS = "log/events"
LOG_SESSION = "log/session"
LOG_JOINTS = "log/joints"
CAN_STATS = "can/stats"
ROBOT_MEASURED = "robot_measured"
ROBOT_DESIRED = "robot_desired"

#: scale applied to the channels of a group before logging (timing in µs reads better than in s)
MICRO = 1e6
#: rad → degrees, for the positions a clinician reads
DEGREES = 180.0 / math.pi


@dataclass(frozen=True, slots=True)
class Series:
    """One scalar series of a group: a column of a channel, times ``scale`` (``sign`` for mirrored limits).

    Attributes:
        channel: the layout channel name.
        column: column index inside the channel (the joint index for per-joint channels).
        name: the series label shown in the viewer.
        scale: factor applied before logging (−1 for the lower torque limit, 1e6 for s → µs).
        unit: the unit of the logged values ("" for none), shown in the label.
    """

    channel: str
    column: int
    name: str
    scale: float = 1.0
    unit: str = ""

    @property
    def label(self) -> str:
        """``name [unit]``, or the name alone."""
        return f"{self.name} [{self.unit}]" if self.unit else self.name


@dataclass(frozen=True, slots=True)
class Group:
    """One entity of scalars, logged with one ``send_columns`` call per batch.

    Attributes:
        entity: the entity path.
        series: the scalars of the entity, in instance order.
        kind: what the blueprint does with it (``tracking``, ``torque``, ``interaction``, ``controller``,
            ``timing``, ``session``).
        joint: the joint name for per-joint groups, "" otherwise.
        derived: "period" when the first series is the cycle period computed from ``t`` differences.
    """

    entity: str
    series: tuple[Series, ...]
    kind: str
    joint: str = ""
    derived: str = ""

    @property
    def names(self) -> list[str]:
        """The series labels, with their units."""
        return [s.label for s in self.series]


def joint_entity(joint: str, signal: str) -> str:
    """``joints/<joint>/<signal>``."""
    return f"joints/{joint}/{signal}"


def plan_groups(layout: SampleLayout) -> list[Group]:
    """The signal groups of ``layout``: only groups whose channels are present, in display order."""
    has = layout.__contains__
    groups: list[Group] = []
    for i, j in enumerate(layout.joint_names):
        for signal, channels, scale, unit in (
            ("position", ("q", "q_d"), 1.0, "rad"),
            ("position_deg", ("q", "q_d"), DEGREES, "°"),
            ("velocity", ("dq", "dq_d"), 1.0, "rad/s"),
            ("error", ("e",), 1.0, "rad"),
        ):
            series = tuple(Series(ch, i, ch, scale, unit) for ch in channels if has(ch))
            if series:
                groups.append(Group(joint_entity(j, signal), series, "tracking", joint=j))
        torque = [Series(ch, i, ch, unit="N·m") for ch in ("tau", "tau_ctrl", "tau_meas") if has(ch)]
        if has("tau_limit"):
            torque += [Series("tau_limit", i, "-limit", -1.0, "N·m"), Series("tau_limit", i, "+limit", unit="N·m")]
        if torque:
            groups.append(Group(joint_entity(j, "torque"), tuple(torque), "torque", joint=j))
        if has("tau_int"):
            groups.append(Group(joint_entity(j, "interaction"), (Series("tau_int", i, "tau_int"),), "interaction",
                                joint=j))
    for name, ch in layout.channels.items():
        if name.startswith("diag."):
            key = name.removeprefix("diag.")
            labels = layout.joint_names if ch.per_joint else tuple(f"{key}[{k}]" for k in range(ch.width))
            groups.append(
                Group(f"controller/{key}", tuple(Series(name, k, lab) for k, lab in enumerate(labels)), "controller")
            )
    if has("t"):
        cycle = [Series("t", 0, "period", MICRO, "µs")]
        if has("lateness"):
            cycle.append(Series("lateness", 0, "lateness", MICRO, "µs"))
        groups.append(Group("timing/cycle", tuple(cycle), "timing", derived="period"))
    compute = tuple(Series(f"time.{p}", 0, p, MICRO, "µs") for p in PHASES if has(f"time.{p}"))
    if compute:
        groups.append(Group("timing/compute", compute, "timing"))
    if has("overruns"):
        groups.append(Group("timing/overruns", (Series("overruns", 0, "overruns"),), "timing"))
    progress = tuple(Series(ch, 0, ch) for ch in ("exercise", "repetition") if has(ch))
    if progress:
        groups.append(Group("session/progress", progress, "session"))
    return groups
