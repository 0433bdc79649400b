"""The default viewer layout shipped with every recording (live, flight-recorder dump and replay).

Left: the 3D view (measured arm solid, desired pose translucent; the camera at ``EYE_POSITION``) above the
run-state / safety-event log (level and message). The side panels start collapsed.
Right, in tabs: per-joint tracking (position with reference, and error), velocities, per-joint torques
with their limits, the controller's sliding surfaces and gains, and timing (period, lateness, compute
per phase, overruns, and CAN statistics when present). Only panels whose entities exist are shown.
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun as rr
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

#: the 3D view's camera [m], in the URDF's base frame (z up, the arm hangs along −z from the shoulder at the
#: origin, ~0.7 m to the hand; flexion turns about −y): in front and to the side, looking at the elbow height
EYE_POSITION, EYE_TARGET, EYE_UP = (0.8, -0.9, 0.0), (0.0, 0.0, -0.3), (0.0, 0.0, 1.0)


#: series colours, the same in every panel: measured blue and desired orange as the two arms of the 3D view
#: (``robot_view``), the limits grey, and one colour per joint where the series are the joints
MEASURED_RGB, DESIRED_RGB, LIMIT_RGB = (60, 120, 210), (255, 140, 30), (150, 150, 150)
SERIES_RGB = {
    "q": MEASURED_RGB, "dq": MEASURED_RGB, "e": MEASURED_RGB, "tau": MEASURED_RGB,
    "q_d": DESIRED_RGB, "dq_d": DESIRED_RGB, "tau_ctrl": (170, 80, 200), "tau_meas": (40, 170, 90),
    "tau_int": (230, 120, 20),
    "-limit": LIMIT_RGB, "+limit": LIMIT_RGB,
}
JOINT_RGB = ((60, 120, 210), (230, 90, 60), (40, 170, 90), (170, 80, 200), (220, 170, 30), (20, 170, 190))


def series_color(name: str, joints: Sequence[str]) -> tuple[int, int, int] | None:
    """The colour of a series label (``entities.Series.name``; a joint name in the controller's groups);
    None when it has none of its own."""
    if name in SERIES_RGB:
        return SERIES_RGB[name]
    if name in joints:
        return JOINT_RGB[list(joints).index(name) % len(JOINT_RGB)]
    return None


def _signal_tabs(groups: Sequence[Group], bus: bool) -> list[rrb.Container]:
    """The right-hand tabs: tracking, velocity, torques, surfaces & gains and timing (each only if present)."""
    present = {g.entity for g in groups}
    joints = list(dict.fromkeys(g.joint for g in groups if g.joint))
    groups_by_entity = {g.entity: g for g in groups}

    def plot(entity: str, name: str) -> rrb.TimeSeriesView:
        g = groups_by_entity.get(entity)
        names = [s.name for s in g.series] if g is not None else []
        colors = [c for c in (series_color(n, joints) for n in names) if c is not None]
        defaults = [rr.SeriesLines(colors=colors)] if colors and len(colors) == len(names) else None
        return rrb.TimeSeriesView(origin=entity, name=name, defaults=defaults)

    def per_joint(signal: str) -> list[rrb.TimeSeriesView]:
        return [plot(joint_entity(j, signal), f"{j} {signal}") for j in joints if joint_entity(j, signal) in present]

    tabs: list[rrb.Container] = []
    tracking = []
    for j in joints:
        shown = ("position_deg" if joint_entity(j, "position_deg") in present else "position", "error")
        panels = [plot(joint_entity(j, s), f"{j} {s}") for s in shown if joint_entity(j, s) in present]
        if panels:
            tracking.append(rrb.Vertical(*panels, row_shares=[2, 1][: len(panels)], name=j))
    if tracking:
        tabs.append(rrb.Grid(*tracking, name="Tracking"))
    if velocity := per_joint("velocity"):
        tabs.append(rrb.Grid(*velocity, name="Velocity"))
    if torque := per_joint("torque"):
        tabs.append(rrb.Grid(*torque, name="Torques"))
    if interaction := per_joint("interaction"):
        tabs.append(rrb.Grid(*interaction, name="Interaction"))
    controller = [plot(g.entity, g.entity.removeprefix("controller/")) for g in groups if g.kind == "controller"]
    if controller:
        tabs.append(rrb.Grid(*controller, name="Surfaces & gains"))
    timing = [plot(g.entity, g.entity) for g in groups if g.kind in ("timing", "session")]
    if bus:
        timing.append(plot(CAN_STATS, "CAN bus"))
    if timing:
        tabs.append(rrb.Vertical(*timing, name="Timing"))
    return tabs


def _event_log_view() -> rrb.TextLogView:
    """Run state, safety events, session and joint status: level and message (the entity is in the message)."""
    enc = rrb.encodings
    return rrb.TextLogView(
        origin="/log", contents=[LOG_STATE, LOG_EVENTS, LOG_SESSION, LOG_JOINTS], name="Run state & events",
        columns=rrb.TextLogColumns(text_log_columns=[
            enc.TextLogColumn("LogLevel"), enc.TextLogColumn("Body"), enc.TextLogColumn("EntityPath", visible=False),
        ]),
    )


def _arm_view() -> rrb.Spatial3DView:
    """The 3D view of the measured and the (translucent) desired arm, from ``EYE_POSITION``."""
    return rrb.Spatial3DView(
        origin="/", contents=[f"/{ROBOT_MEASURED}/**", f"/{ROBOT_DESIRED}/**"],
        name="Exoskeleton (desired: translucent)",
        eye_controls=rrb.EyeControls3D(position=EYE_POSITION, look_target=EYE_TARGET, eye_up=EYE_UP),
    )


def default_blueprint(groups: Sequence[Group], *, robot: bool = True, bus: bool = False) -> rrb.Blueprint:
    """The layout for the signal ``groups`` of a recording (``entities.plan_groups``); ``bus`` adds the
    CAN statistics panel."""
    tabs = _signal_tabs(groups, bus)
    left: list[rrb.View] = [_arm_view()] if robot else []
    left.append(_event_log_view())
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*left, row_shares=[3, 2][: len(left)]),
            rrb.Tabs(*tabs, name="Signals") if tabs else rrb.TextLogView(origin="/log", name="log"),
            column_shares=[2, 3],
        ),
        # the views get the window; the panels are one click away, the time panel keeps its play controls
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"), rrb.TimePanel(state="collapsed"),
    )
