"""Causes (what can trip) and reactions (what the supervisor does about it), with the safe defaults.

A reaction is a stop category (IEC 60204-1) or a warning:

- ``stop2``: decelerate to rest (Ruckig, within the stop time), then hold the stop pose with gravity
  compensation. The arm never drops. Needs a trustworthy state and actuators.
- ``stop1``: the same deceleration, then torque off with the brakes engaged.
- ``stop0``: torque off with the brakes engaged at once.
- ``warn``: record the event (on its onset) and carry on; only where the limiter already contains it.

``ALLOWED`` keeps a config from choosing an unsafe reaction: a cause that makes the measured state or the
actuators untrustworthy (non-finite, stale, a drive or communication fault, a drive not following) allows
only ``stop0``, because a deceleration needs both; an e-stop allows ``stop0`` or ``stop1``.
"""

from __future__ import annotations

import enum


class Cause(enum.StrEnum):
    """Every reason the supervisor can leave normal operation. Values are the config keys."""

    POSITION_ROM = "position_rom"  # outside the patient's range of motion (+ margin), moving outward
    POSITION_LIMIT = "position_limit"  # outside the mechanical limits
    OVERSPEED = "overspeed"  # |q̇| above the velocity limit
    TORQUE_SATURATION = "torque_saturation"  # |τ requested| ≥ peak for the saturation time
    TORQUE_RATE = "torque_rate"  # |Δτ requested| above the jump threshold
    NONFINITE_STATE = "nonfinite_state"  # NaN/inf in q or q̇
    NONFINITE_COMMAND = "nonfinite_command"  # NaN/inf in the controller's torque
    TRACKING_ERROR = "tracking_error"  # |q − q_d| above the bound
    STALE_STATE = "stale_state"  # same stamp / frozen sensor / STALE flag for N cycles
    OVERRUN_STREAK = "overrun_streak"  # N consecutive late cycles
    STALL = "stall"  # one gap of N control periods or more between two measured states
    BACKGROUND_EXCEPTION = "background_exception"  # a background thread stored an exception
    CONTROLLER_EXCEPTION = "controller_exception"  # the controller raised in the cycle
    DRIVE_FAULT = "drive_fault"  # a drive reports DRIVE_FAULT or COMM_LOST, or left operation while in control
    NOT_FOLLOWING = "not_following"  # an enabled drive reports NOT_FOLLOWING: the command does not act
    THERMAL = "thermal"  # the i²t budget is exhausted (the limiter folds back)
    ESTOP = "estop"  # operator, e-stop input or drill
    STOP = "stop"  # operator stop, Ctrl-C / SIGTERM, end of session
    INTERACTION_TORQUE = "interaction_torque"  # |τ_int| above the patient's bound for the monitor's window
    SPASTICITY_CATCH = "spasticity_catch"  # a sudden resistance opposing the motion


class Reaction(enum.StrEnum):
    """What to do about a cause. Ordered by severity through ``severity`` (stop0 is the most severe)."""

    WARN = "warn"
    YIELD = "yield"  # pause: decelerate and hold with the compliant hold law, resumable (interaction causes)
    STOP2 = "stop2"
    STOP1 = "stop1"
    STOP0 = "stop0"

    @property
    def category(self) -> int:
        """The IEC 60204-1 stop category (3 for a warning, which stops nothing)."""
        return {"warn": 3, "yield": 2, "stop2": 2, "stop1": 1, "stop0": 0}[self.value]


_ALL_STOPS = frozenset({Reaction.STOP2, Reaction.STOP1, Reaction.STOP0})
_UNTRUSTED_STATE = frozenset({Reaction.STOP0})

#: the safe defaults
DEFAULT_REACTIONS: dict[Cause, Reaction] = {
    Cause.POSITION_ROM: Reaction.STOP2,
    Cause.POSITION_LIMIT: Reaction.STOP1,
    Cause.OVERSPEED: Reaction.STOP1,
    Cause.TORQUE_SATURATION: Reaction.STOP2,
    Cause.TORQUE_RATE: Reaction.STOP2,
    Cause.NONFINITE_STATE: Reaction.STOP0,
    Cause.NONFINITE_COMMAND: Reaction.STOP2,
    Cause.TRACKING_ERROR: Reaction.STOP2,
    Cause.STALE_STATE: Reaction.STOP0,
    Cause.OVERRUN_STREAK: Reaction.STOP1,
    Cause.STALL: Reaction.STOP1,
    Cause.BACKGROUND_EXCEPTION: Reaction.STOP2,
    Cause.CONTROLLER_EXCEPTION: Reaction.STOP2,
    Cause.DRIVE_FAULT: Reaction.STOP0,
    Cause.NOT_FOLLOWING: Reaction.STOP0,
    Cause.THERMAL: Reaction.STOP2,
    Cause.ESTOP: Reaction.STOP0,
    Cause.STOP: Reaction.STOP2,
    Cause.INTERACTION_TORQUE: Reaction.YIELD,
    Cause.SPASTICITY_CATCH: Reaction.YIELD,
}

#: the reactions a config may choose per cause
ALLOWED: dict[Cause, frozenset[Reaction]] = {
    **{c: _ALL_STOPS for c in Cause},
    Cause.TORQUE_SATURATION: _ALL_STOPS | {Reaction.WARN},
    Cause.TORQUE_RATE: _ALL_STOPS | {Reaction.WARN},
    Cause.TRACKING_ERROR: _ALL_STOPS | {Reaction.WARN},
    Cause.THERMAL: _ALL_STOPS | {Reaction.WARN},
    Cause.OVERRUN_STREAK: _ALL_STOPS | {Reaction.WARN},
    Cause.NONFINITE_STATE: _UNTRUSTED_STATE,
    Cause.STALE_STATE: _UNTRUSTED_STATE,
    Cause.DRIVE_FAULT: _UNTRUSTED_STATE,
    Cause.NOT_FOLLOWING: _UNTRUSTED_STATE,
    Cause.ESTOP: frozenset({Reaction.STOP0, Reaction.STOP1}),
    Cause.STOP: frozenset({Reaction.STOP2, Reaction.STOP1}),
    Cause.INTERACTION_TORQUE: frozenset({Reaction.YIELD, Reaction.STOP2}),
    Cause.SPASTICITY_CATCH: frozenset({Reaction.YIELD, Reaction.STOP2}),
}


def check_reactions(reactions: dict[Cause, Reaction]) -> dict[Cause, Reaction]:
    """Every cause with a reaction (defaults filled in); ValueError names a cause whose choice is unsafe."""
    full = {**DEFAULT_REACTIONS, **reactions}
    for cause, reaction in full.items():
        if reaction not in ALLOWED[cause]:
            allowed = ", ".join(sorted(r.value for r in ALLOWED[cause]))
            raise ValueError(f"reaction {reaction.value!r} is not allowed for {cause.value}; allowed: {allowed}")
    return full
