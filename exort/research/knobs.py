"""The tuner's search space (``exort tune``, ``exort.research.tuning``): which knobs each row has, the shape
each per-joint knob keeps across the joints, and the map between knob values and a config's params.

Only the reaching/feedback gains (and a bounded dynamic law's reaching pole, an ELM's rates) are searched
(``search_space``): the surfaces α₁, α₂ and γ are the protocol's (``exort.controllers.design``). Each knob is
a scalar searched on a log scale, a per-joint gain that scalar times the config's own shape across the joints,
or a profile of the nominal model at q = 0 where the config gives one value (``knob_profiles``), so that the
first trial is the config exactly (``initial_point`` inverts ``apply_knobs``). Two knobs are not YAML keys:
``elm.max_ratio`` (the ELM's gain range) and ``elm.disturbance_share`` (its learned disturbance's rate as a
share of ``sliding_mode.disturbance_limit``).

Units: the gains' own (rad/s², rad/s³, N·m/rad, ...). Nothing here runs in a control loop.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from exort.controllers.sliding_mode import disturbance_limit
from exort.model import RobotModel
from hal.errors import ConfigError


@dataclass(frozen=True)
class Knob:
    """One searched scalar: params[key] = x (scalar) or x · profile (per joint); x in [lo, hi], log scale."""

    key: str
    lo: float
    hi: float
    profile: str | None = None  # None | "accel" | "torque"


def search_space(params: dict[str, Any], kind: str) -> list[Knob]:
    """The knobs tuned for a controller of ``kind`` with ``params`` (see the module docstring)."""
    if kind == "sliding_mode":
        dynamic = params.get("law") == "dynamic"
        knobs = [Knob("k1", 0.5, 3000.0, "accel"), Knob("k2", 0.05, 300.0 if dynamic else 3000.0, "accel")]
        if params.get("exponential", False):
            knobs.append(Knob("k3", 1.01, 3.0))
        if dynamic and params.get("bounded", True):  # under the observer's 2π·40 Hz (docs/controllers.md)
            knobs.append(Knob("reach_pole", 5.0, 200.0))
        if params.get("gains") == "elm":
            knobs += [Knob("elm.eta", 1e-3, 1e3), Knob("elm.max_ratio", 1.0, 30.0)]
            if params.get("elm", {}).get("disturbance_rate", 0.0) > 0.0:  # an ELM that learns the disturbance
                knobs += [Knob("elm.disturbance_share", 0.01, 1.0), Knob("elm.disturbance_leakage", 0.1, 30.0)]
        return knobs
    if kind == "fnn":
        return [Knob("k_s", 0.1, 300.0), Knob("k_r", 0.05, 3000.0, "accel"), Knob("gamma_w", 1e-2, 1e4, "accel")]
    if kind == "pd_gravity":
        return [Knob("kp", 5.0, 5000.0, "torque"), Knob("kd", 0.5, 500.0, "torque")]
    if kind == "computed_torque":
        return [Knob("kp", 1.0, 5000.0), Knob("kd", 0.5, 300.0)]
    raise ConfigError(f"no search space for controller type {kind!r}")


def joint_profiles(robot: RobotModel) -> dict[str, np.ndarray]:
    """The per-joint profiles of the nominal model at q = 0 (``accel``: M₁₁/M_ii, ``torque``: M_ii/M₁₁)."""
    d = np.diag(robot.mass_matrix(np.zeros(robot.n)))
    return {"accel": d[0] / d, "torque": d / d[0]}


def knob_profiles(robot: RobotModel, params: dict[str, Any], knobs: Sequence[Knob]) -> dict[str, np.ndarray]:
    """Each per-joint knob's shape across the joints (first joint 1), by knob key: the config's own vector
    divided by its first entry, or the model's profile (``joint_profiles``) where the config gives a scalar
    or a vector that starts at 0."""
    model = joint_profiles(robot)
    out = {}
    for knob in knobs:
        if knob.profile is None:
            continue
        raw = np.atleast_1d(np.asarray(_param(params, knob.key, 0.0), dtype=float))
        out[knob.key] = raw / raw[0] if raw.size == robot.n and raw[0] > 0.0 else model[knob.profile]
    return out


def _param(params: dict[str, Any], key: str, default: Any) -> Any:
    """``params[key]``, where ``elm.x`` is ``params["elm"]["x"]``."""
    if key.startswith("elm."):
        return params.get("elm", {}).get(key[4:], default)
    return params.get(key, default)


def _round(v: float) -> float:
    return float(f"{v:.4g}")


def _round_down(v: float) -> float:
    """v > 0 to 4 significant digits, never above v: a value at its limit stays within it."""
    unit = 10.0 ** (math.floor(math.log10(v)) - 3)
    return _round(math.floor(v / unit) * unit)


def apply_knobs(params: dict[str, Any], knobs: Sequence[Knob], x: Sequence[float],
                profiles: dict[str, np.ndarray]) -> dict[str, Any]:
    """A copy of ``params`` with the knob values set (vectors rounded to 4 significant digits).

    ``elm.max_ratio`` is not a YAML key: it sets the ELM's bounds to [K, ratio · K] around the (tuned)
    k1, k2, so the adaptive gains start at the constant gains and may grow by at most that ratio. Nor is
    ``elm.disturbance_share``: it sets the learned disturbance's rate Γ to that share of its largest,
    ``disturbance_limit`` of the (tuned) reaching pole.
    """
    out = copy.deepcopy(params)
    ratio = share = None
    for knob, value in zip(knobs, x, strict=True):
        val: Any = _round(value) if knob.profile is None else [_round(value * w) for w in profiles[knob.key]]
        if knob.key == "elm.max_ratio":
            ratio = float(value)
            continue
        if knob.key == "elm.disturbance_share":
            share = float(value)
            continue
        if knob.key.startswith("elm."):
            out.setdefault("elm", {})[knob.key[4:]] = val
        else:
            out[knob.key] = val
    if share is not None:
        out["elm"]["disturbance_rate"] = _round_down(share * disturbance_limit(out["reach_pole"]))
    if ratio is not None:
        elm = out.setdefault("elm", {})
        for k in ("k1", "k2"):
            base = np.atleast_1d(np.asarray(out[k], dtype=float))
            elm[f"{k}_min"] = [_round(b) for b in base]
            elm[f"{k}_max"] = [_round(b * ratio) for b in base]
    return out


def initial_point(params: dict[str, Any], knobs: Sequence[Knob], profiles: dict[str, np.ndarray]) -> list[float]:
    """The knob values that reproduce the current config (first joint's value for per-joint gains)."""
    x = []
    for knob in knobs:
        if knob.key == "elm.max_ratio":
            elm = params.get("elm", {})
            kmax = np.atleast_1d(np.asarray(elm.get("k1_max", params["k1"]), dtype=float))
            v = float(kmax[0] / np.atleast_1d(np.asarray(params["k1"], dtype=float))[0])
        elif knob.key == "elm.disturbance_share":
            v = float(params["elm"]["disturbance_rate"]) / disturbance_limit(params["reach_pole"])
        else:
            raw = _param(params, knob.key, None)
            v = float(np.atleast_1d(np.asarray(raw, dtype=float))[0]) if raw is not None else knob.lo
        x.append(min(max(v, knob.lo), knob.hi))
    return x
