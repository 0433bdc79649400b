"""The rows of a comparison under a protocol (``exort compare --bandwidth HZ | --protocol paper``).

- No protocol: every row runs exactly as its config file says (a name or a path).
- ``paper``: the paper's printed surfaces (α₁ = 1.5, α₂ = 0.75, γ = 1.3 on the terminal rows) and its
  printed, unbounded reaching law, from ``configs/controllers/paper/<row>.yaml``; rows without a
  paper config (the baselines) run as shipped.
- ``bandwidth``: every row's surface placed by ``exort.controllers.design.bandwidth_overrides`` so that
  its ideal motion has the floor F* of a first-order motion at 2π·HZ on this scenario's initial error.

Every row carries its floor F (``design.row_floor``: the ISE of its ideal motion on the scenario), so
that a table can give the excess X = ISE/F − 1. Units: Hz, rad²·s. Offline work.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from exort.config import read_yaml
from exort.controllers import controller_config_path
from exort.controllers.design import bandwidth_overrides, row_floor
from exort.model import RobotModel
from exort.paths import CONFIG_DIR
from exort.research.scenario import Scenario

#: the paper protocol's configs
PAPER_DIR = CONFIG_DIR / "controllers" / "paper"
PROTOCOLS = ("paper",)


@dataclass(frozen=True)
class Row:
    """One row of a comparison: the config it runs, the params it overrides and its floor F [rad²·s]."""

    config: str
    overrides: dict[str, Any] | None
    floor: float | None


def protocol_label(bandwidth_hz: float | None, protocol: str | None) -> str:
    """How the rows were designed, as the table and the JSON say it."""
    if protocol == "paper":
        return "paper: the paper's printed surfaces and reaching law"
    if bandwidth_hz is not None:
        return f"bandwidth {bandwidth_hz:g} Hz: every row's ideal motion has the floor F*"
    return "as configured: every row runs its config file"


def design_rows(scenario: Scenario, controllers: list[str], robot: RobotModel, *,
                bandwidth_hz: float | None = None, protocol: str | None = None) -> list[Row]:
    """The rows for ``controllers`` (names or paths) on ``scenario`` under the protocol (module docstring)."""
    if bandwidth_hz is not None and protocol is not None:
        raise ValueError("--bandwidth and --protocol exclude each other")
    ref = scenario.reference.sample(0.0)
    e0, de0 = scenario.q0 - ref.q, scenario.dq0 - ref.dq
    rows = []
    for name in controllers:
        config = name
        if protocol == "paper" and (PAPER_DIR / f"{name}.yaml").is_file():
            config = str(PAPER_DIR / f"{name}.yaml")
        cfg = read_yaml(controller_config_path(config))
        kind, params = str(cfg.get("type")), dict(cfg.get("params", {}))
        overrides = None
        if bandwidth_hz is not None:
            params, _ = bandwidth_overrides(kind, params, e0, de0, robot, bandwidth_hz, scenario.duration)
            overrides = params
        rows.append(Row(config, overrides, row_floor(kind, params, e0, de0, robot, scenario.duration)))
    return rows
