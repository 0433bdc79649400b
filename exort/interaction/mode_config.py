"""An exercise's ``mode:`` in a session file: which interaction mode, with its parameters, checked.

``mode: passive`` (the default when the key is absent) or a mapping ``{name: <mode>, <parameter>: ...}``.
Every parameter has a default and a safe range (docs/modes.md); a value outside it, an unknown key or a
mode that does not exist is a ``ConfigError`` naming the file, the exercise's key (``exercises[2].mode``),
the parameter and the value, on one line. Per-joint parameters take one number or one per joint.

Units: angles (``tunnel``, ``wall_margin``) in the session file's ``units``; the rest SI: kg·m²
(``inertia``), N·m·s/rad (dampings), N·m/rad (stiffnesses, gains), % (``fraction``).
``build_mode`` turns a spec into an ``exort.interaction.modes`` mode for a robot and a patient's range of
motion. Start-up only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from exort.interaction.modes import (
    MODE_NAMES,
    AssistAsNeeded,
    InteractionMode,
    VirtualArm,
    resistive,
    transparent,
    weight_support,
)
from exort.model import RobotModel
from hal.config_section import Section
from hal.types import FloatArray

if TYPE_CHECKING:
    from exort.trajectory.session import Session

BoolArray = NDArray[np.bool_]

#: the default virtual arm per joint: the joint's own inertia and viscous friction (the dynamics it stands
#: for), capped at these [kg·m², N·m·s/rad], the inertia not below ``INERTIA_FLOOR`` (docs/modes.md)
INERTIA_CAP, DAMPING_CAP, INERTIA_FLOOR = 0.05, 0.5, 0.02
#: (key, default, lo, hi, per joint, is an angle) of every mode's virtual arm and walls; default None: the
#: robot's (``INERTIA_CAP`` above)
_ARM_KEYS: tuple[tuple[str, float | None, float, float, bool, bool], ...] = (
    ("inertia", None, 0.005, 5.0, True, False),
    ("damping", None, 0.0, 50.0, True, False),
    ("wall_margin", 0.05, 0.0, 0.5, False, True),
    ("wall_stiffness", 200.0, 0.0, 2000.0, False, False),
    ("wall_damping", 5.0, 0.0, 100.0, False, False),
)
#: the keys of each mode's own law, in the same form
_LAW_KEYS: dict[str, tuple[tuple[str, float, float, float, bool, bool], ...]] = {
    "passive": (),
    "transparent": (),
    "weight_support": (("fraction", 100.0, 0.0, 100.0, False, False),),
    "resistive": (("stiffness", 5.0, 0.0, 200.0, True, False), ("viscous", 1.0, 0.0, 50.0, True, False)),
    "active_assisted": (
        ("tunnel", 0.05, 0.0, 0.5, True, True), ("gain", 60.0, 0.0, 500.0, True, False),
        ("path_damping", 2.0, 0.0, 50.0, True, False), ("forgetting", 0.85, 0.01, 1.0, False, False),
        ("learning", 2000.0, 0.0, 1e5, False, False), ("gain_max", 300.0, 0.0, 1000.0, True, False),
    ),
}


@dataclass(frozen=True)
class ModeSpec:
    """A checked ``mode:``: its name and parameters (rad and SI; per-joint ones arrays of n, others 0-d)."""

    name: str = "passive"
    params: dict[str, FloatArray] = field(default_factory=dict)

    @property
    def interactive(self) -> bool:
        return self.name != "passive"


def read_mode(ex: Section, n: int, scale: float, label: str) -> ModeSpec:
    """The ``mode`` key of exercise section ``ex`` (absent: passive); angles times ``scale`` give rad."""
    if not ex.has("mode"):
        return ModeSpec()
    if isinstance(ex.data["mode"], str):  # the name alone: every parameter at its default
        name = ex.choice("mode", MODE_NAMES)
        sec = Section({}, ex.file, ex.key("mode"))
    else:
        sec = ex.section("mode")
        name = sec.choice("name", MODE_NAMES)
    keys = _LAW_KEYS[name] + (_ARM_KEYS if name != "passive" else ())
    params: dict[str, FloatArray] = {}
    for key, default, lo, hi, per_joint, angle in keys:
        unit = scale if angle else 1.0
        if default is None and not sec.has(key):
            continue
        if per_joint:
            values = sec.vector(key, n, None if default is None else default / unit) * unit
            bad = np.flatnonzero(~((values >= lo) & (values <= hi)))
            if bad.size:
                j = int(bad[0])
                raise sec.error(key, f"{label}: mode {name}: joint {j}: value {values[j] / unit:g} is outside "
                                     f"[{lo / unit:g}, {hi / unit:g}]")
            params[key] = values
        else:
            value = sec.take(key, float, None if default is None else default / unit)
            if isinstance(value, float) and not (np.isfinite(value) and lo <= value * unit <= hi):
                raise sec.error(key, f"{label}: mode {name}: value {value:g} is outside [{lo / unit:g}, {hi / unit:g}]")
            params[key] = np.asarray(float(value) * unit)
    sec.done()
    return ModeSpec(name, params)


def moved_joints(session: Session, exercise: int) -> BoolArray:
    """The joints the targets of the session's ``exercise`` move, from its start posture on."""
    steps = [st.target for st in session.steps if st.exercise == exercise]
    return np.ptp(np.array(steps), axis=0) > 0.0 if steps else np.zeros(len(session.home), dtype=bool)


def build_mode(spec: ModeSpec, robot: RobotModel, rom: FloatArray, rest: FloatArray,
               moved: BoolArray) -> InteractionMode:
    """The mode of ``spec`` for ``robot``, a patient's range of motion (n, 2) [rad], the exercise's start
    pose [rad] (the resistive mode's rest, where the default virtual inertia is taken) and the joints the
    exercise moves (the ones weight_support leaves a share of the weight to)."""
    if not spec.interactive:
        return InteractionMode()
    p = {"inertia": np.clip(np.diag(robot.mass_matrix(np.asarray(rest, dtype=float))), INERTIA_FLOOR, INERTIA_CAP),
         "damping": np.minimum(robot.viscous_friction, DAMPING_CAP), **spec.params}

    def joints(key: str) -> FloatArray:
        return np.broadcast_to(np.asarray(p[key], dtype=float), (len(rom),)).copy()

    arm = VirtualArm(joints("inertia"), joints("damping"), rom, wall_margin=float(p["wall_margin"]),
                     wall_stiffness=float(p["wall_stiffness"]), wall_damping=float(p["wall_damping"]))
    if spec.name == "transparent":
        return transparent(arm)
    if spec.name == "weight_support":
        return weight_support(arm, robot.gravity, np.where(moved, float(p["fraction"]) / 100.0, 1.0))
    if spec.name == "resistive":
        return resistive(arm, joints("stiffness"), joints("viscous"), np.asarray(rest, dtype=float))
    return AssistAsNeeded(arm, tunnel=joints("tunnel"), gain=joints("gain"), path_damping=joints("path_damping"),
                          forgetting=float(p["forgetting"]), learning=float(p["learning"]),
                          gain_max=joints("gain_max"))
