"""Control laws, found by name.

A controller is configured by ``configs/controllers/<name>.yaml``::

    type: <kind>          # a key of KINDS below
    description: ...      # one line, shown in tables
    params: {...}         # the kind's parameters (validated by the kind's from_config)

``KINDS`` maps a kind to ``"module:factory"``; the factory is ``factory(robot, params: Section, name)``
and is imported lazily. ``make_controller(name_or_path, robot)`` builds one.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from exort.config import read_yaml
from exort.controllers.base import Controller
from exort.model import RobotModel
from exort.paths import find_config, shipped
from hal.config_section import Section

#: controller kind -> "module:factory(robot, params, name) -> Controller"
KINDS: dict[str, str] = {
    "pd_gravity": "exort.controllers.baselines:PDGravity.from_config",
    "computed_torque": "exort.controllers.baselines:ComputedTorque.from_config",
    "sliding_mode": "exort.controllers.sliding_mode:SlidingMode.from_config",
    "fnn": "exort.controllers.fnn:AsmcFnn.from_config",
}


def controller_names() -> list[str]:
    """Names of the shipped controller configs."""
    return shipped("controllers")


def controller_config_path(name_or_path: str | Path) -> Path:
    """The YAML file for a controller name or path."""
    return find_config(name_or_path, "controllers", f"unknown controller {str(name_or_path)!r}", name_file=False)


def make_controller(name_or_path: str | Path, robot: RobotModel, overrides: dict[str, Any] | None = None) -> Controller:
    """Build the controller configured by ``configs/controllers/<name>.yaml`` (or a path) on ``robot``.

    ``overrides`` replaces entries of ``params`` (used by tuning). Raises ConfigError naming the file and key.
    """
    path = controller_config_path(name_or_path)
    sec = Section(read_yaml(path), str(path))
    kind = sec.choice("type", KINDS)
    sec.take("description", str, "")
    params = dict(sec.take("params", dict, {}))
    sec.done()
    if overrides:
        params.update(overrides)
    module_name, _, attr = KINDS[kind].partition(":")
    factory: Any = importlib.import_module(module_name)
    for part in attr.split("."):
        factory = getattr(factory, part)
    controller: Controller = factory(robot, Section(params, str(path), "params"), path.stem)
    return controller
