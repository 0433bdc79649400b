"""The default viewer layout shipped with every recording (live, flight-recorder dump and replay).

Left: the 3D view (measured arm solid, desired pose translucent) above the run-state / safety-event log.
Right, in tabs: per-joint tracking (position with reference, and error), velocities, per-joint torques
with their limits, the controller's sliding surfaces and gains, and timing (period, lateness, compute
per phase, overruns, and CAN statistics when present). Only panels whose entities exist are shown.
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from exort.telemetry.entities import (
    CAN_STATS,
    LOG_EVENTS,
    LOG_JOINTS,
    LOG_SESSION,
    LOG_STATE,
    ROBOT_DESIRED,
    ROBOT_MEASURED,
    Group,
    joint_entity,
)


def default_blueprint(groups: Sequence[Group], *, robot: bool = True, bus: bool = False) -> rrb.Blueprint:
    """The layout for the signal ``groups`` of a recording (``entities.plan_groups``); ``bus`` adds the
    CAN statistics panel."""
    present = {g.entity for g in groups}
    joints = list(dict.fromkeys(g.joint for g in groups if g.joint))

    def plot(entity: str, name: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(origin=entity, name=name)

    tabs: list[rrb.Container] = []
    tracking = []
    for j in joints:
        panels = [plot(joint_entity(j, s), f"{j} {s}") for s in ("position", "error") if joint_entity(j, s) in present]
        if panels:
            tracking.append(rrb.Vertical(*panels, row_shares=[2, 1][: len(panels)], name=j))
    if tracking:
        tabs.append(rrb.Grid(*tracking, name="Tracking"))
    velocity = [plot(joint_entity(j, "velocity"), f"{j} velocity") for j in joints
                if joint_entity(j, "velocity") in present]
    if velocity:
        tabs.append(rrb.Grid(*velocity, name="Velocity"))
    torque = [plot(joint_entity(j, "torque"), f"{j} torque") for j in joints if joint_entity(j, "torque") in present]
    if torque:
        tabs.append(rrb.Grid(*torque, name="Torques"))
    controller = [plot(g.entity, g.entity.removeprefix("controller/")) for g in groups if g.kind == "controller"]
    if controller:
        tabs.append(rrb.Grid(*controller, name="Surfaces & gains"))
    timing = [plot(g.entity, g.entity) for g in groups if g.kind in ("timing", "session")]
    if bus:
        timing.append(plot(CAN_STATS, "CAN bus"))
    if timing:
        tabs.append(rrb.Vertical(*timing, name="Timing"))

    log = rrb.TextLogView(origin="/log", contents=[LOG_STATE, LOG_EVENTS, LOG_SESSION, LOG_JOINTS],
                          name="Run state & events")
    left: list[rrb.View] = []
    if robot:
        left.append(rrb.Spatial3DView(origin="/", contents=[f"/{ROBOT_MEASURED}/**", f"/{ROBOT_DESIRED}/**"],
                                      name="Exoskeleton (desired: translucent)"))
    left.append(log)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*left, row_shares=[3, 2][: len(left)]),
            rrb.Tabs(*tabs, name="Signals") if tabs else rrb.TextLogView(origin="/log", name="log"),
            column_shares=[2, 3],
        ),
        collapse_panels=False,
    )
