"""The words of a refused reset: why each cause that still holds holds, with the joint, value and limit.

``persisting_causes`` is ``SafetySupervisor.persisting``: called when a reset is asked for, and by the
status and the report (off the fast path: it allocates).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from hal.types import JointState, JointStatus
from safety.limiter import CommandLimiter
from safety.limits import LimitSet
from safety.monitors import BackgroundFaults, Monitors
from safety.reactions import Cause


class ResetContext(Protocol):
    """What the words need of the supervisor (``SafetySupervisor`` has these)."""

    limits: LimitSet
    monitors: Monitors
    background: BackgroundFaults
    limiter: CommandLimiter
    drive_causes: Callable[[], list[str]] | None
    estop_input: bool

    @property
    def settled(self) -> bool: ...


def persisting_causes(sup: ResetContext, state: JointState | None) -> list[str]:
    """The causes that still hold now (each named, ``describe_present``), which refuse a reset."""
    names = sup.limits.names
    out = [describe_present(sup, cause, state, names) for cause in sorted(sup.monitors.present)]
    if sup.limiter.folded.any():
        joints = [names[j] for j in np.flatnonzero(sup.limiter.folded)]
        out.append(f"thermal: i²t fold-back still active on {', '.join(joints)} (wait for it to cool)")
    if sup.estop_input:
        out.append("estop: the e-stop input is still pressed")
    if not sup.settled:
        out.append("the stop is still decelerating")
    return out


def describe_present(sup: ResetContext, cause: Cause, state: JointState | None, names: list[str]) -> str:
    """One line naming why ``cause`` still holds (for a refused reset), from the supervisor's state."""
    lim = sup.limits
    if state is None:
        return cause.value
    q, dq = state.q, state.dq
    if cause is Cause.POSITION_LIMIT:
        bad = np.flatnonzero((q > lim.position_max) | (q < lim.position_min))
        return "; ".join(
            f"position_limit: {names[j]} at {q[j]:.4g} rad is outside its mechanical limits "
            f"[{lim.position_min[j]:.4g}, {lim.position_max[j]:.4g}] rad (check the encoder and homing)"
            for j in bad
        ) or cause.value
    if cause is Cause.POSITION_ROM:
        bad = np.flatnonzero((q > lim.rom_hi) | (q < lim.rom_lo))
        return "; ".join(
            f"position_rom: {names[j]} at {q[j]:.4g} rad is still moving out of its range of motion "
            f"[{lim.rom_min[j]:.4g}, {lim.rom_max[j]:.4g}] rad" for j in bad
        ) or cause.value
    if cause is Cause.OVERSPEED:
        bad = np.flatnonzero(np.abs(dq) > lim.velocity_max)
        return "; ".join(
            f"overspeed: {names[j]} still at {dq[j]:.4g} rad/s (limit {lim.velocity_max[j]:.4g} rad/s)" for j in bad
        ) or cause.value
    if cause is Cause.STALE_STATE:
        mon = sup.monitors
        who = "the joint state" if mon.stale_joint < 0 else f"{names[mon.stale_joint]}'s position"
        return f"stale_state: {who} has repeated for {mon.stale_count} cycles"
    if cause is Cause.BACKGROUND_EXCEPTION and sup.background.first is not None:
        src, exc = sup.background.first
        return f"background_exception: {src} failed with {exc!r} (restart the session)"
    if cause is Cause.DRIVE_FAULT:
        named = sup.drive_causes() if sup.drive_causes is not None else []
        return "drive_fault: a drive still reports a fault or lost communication" + (
            f" ({'; '.join(named)})" if named else "")
    if cause is Cause.NOT_FOLLOWING:
        bad = np.flatnonzero(state.status & np.uint32(JointStatus.NOT_FOLLOWING))
        return "; ".join(f"not_following: {names[j]}'s drive is enabled and still does not follow the command"
                         for j in bad) or cause.value
    if cause is Cause.NONFINITE_STATE:
        return "nonfinite_state: the measured state is still not finite"
    if cause is Cause.OVERRUN_STREAK:
        return f"overrun_streak: {sup.monitors.overrun_count} late cycles in a row"
    return cause.value
