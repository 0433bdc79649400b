"""A run's time series as Parquet (``exort compare --traces DIR``): enough to recompute every index.

One file per row, ``<DIR>/<scenario>/<controller>.parquet``, one record per control sample k (t_k = k / rate):

- ``t`` [s]; per joint J (the robot config's joint names) ``q.J`` [rad], ``q_d.J`` [rad], ``dq.J`` [rad/s],
  ``dq_d.J`` [rad/s] and ``tau.J`` [N·m], the torque the loop wrote over [t_k, t_{k+1});
- every controller diagnostic ``D.J`` the run has: the surfaces ``s`` [rad/s] and ``sigma`` [rad/s²], ``u_dot``
  [N·m/s], the adaptive gains ``K1``, ``K2``, the ELM's learned disturbance ``d_hat`` and the FNN's ``f_hat``
  (units in ``DIAGNOSTIC_UNITS``).

Each column's unit is in its field metadata (``unit``). The schema metadata (JSON strings) holds what the
indices need beside the samples: ``scenario``, ``controller``, ``joints``, ``torque_peak`` [N·m] and
``torque_rate_limit`` [N·m/s] (SATURATED), ``step_torque`` [N·m] and ``step_start`` [s] of the scenario's
step loads (RECOVERY; null without), ``scenario_source``, ``diverged``, and ``controller_config``, the
controller YAML the row ran (the constant gains). A diverged run is written up to its divergence.
Offline work only.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from exort.model import RobotModel
from exort.research.scenario import Scenario
from exort.research.simulate import SimResult
from hal.types import FloatArray

#: unit of each per-joint state channel of the trace
STATE_UNITS = {"q": "rad", "q_d": "rad", "dq": "rad/s", "dq_d": "rad/s", "tau": "N*m"}
#: units of the controllers' diagnostics (``Controller.diagnostics``); K1, K2 are the dynamic law's [rad/s³],
#: d_hat its ELM's learned disturbance
DIAGNOSTIC_UNITS = {"s": "rad/s", "sigma": "rad/s^2", "u_dot": "N*m/s", "K1": "rad/s^3", "K2": "rad/s^3",
                    "d_hat": "rad/s^3", "f_hat": "rad/s^2"}


def _columns(r: SimResult, joints: Sequence[str]) -> list[tuple[str, FloatArray, str]]:
    """(column name, values, unit) of every column, in file order."""
    cols = [("t", r.t, "s")]
    series = [(name, getattr(r, name), unit) for name, unit in STATE_UNITS.items()]
    series += [(name, values, DIAGNOSTIC_UNITS.get(name, "")) for name, values in r.diagnostics.items()]
    for name, values, unit in series:
        cols += [(f"{name}.{joint}", values[:, j], unit) for j, joint in enumerate(joints)]
    return cols


def write_trace(r: SimResult, robot: RobotModel, path: Path, scenario: Scenario, controller_config: str = "") -> Path:
    """Write one run's trace (see the module docstring) to ``path``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    fields, arrays = [], []
    for name, values, unit in _columns(r, robot.joint_names):
        fields.append(pa.field(name, pa.float64(), metadata={"unit": unit}))
        arrays.append(pa.array(np.ascontiguousarray(values, dtype=float)))
    meta = {"scenario": r.scenario, "controller": r.controller, "joints": robot.joint_names,
            "torque_peak": robot.torque_peak.tolist(), "torque_rate_limit": robot.torque_rate_limit.tolist(),
            "diverged": r.diverged, "controller_config": controller_config, "scenario_source": scenario.source,
            "step_torque": _listed(scenario.step_torque), "step_start": _listed(scenario.step_start)}
    schema = pa.schema(fields, metadata={k: json.dumps(v) for k, v in meta.items()})
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_arrays(arrays, schema=schema), path)
    return path


def _listed(x: FloatArray | None) -> list[float] | None:
    return None if x is None else [float(v) for v in x]


def read_trace(path: str | Path) -> tuple[dict[str, FloatArray], dict[str, Any]]:
    """A trace's series, per-joint ones stacked to (N, n) arrays under their channel name (``t`` is (N,)), and
    its schema metadata decoded."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    meta = {k.decode(): json.loads(v) for k, v in (table.schema.metadata or {}).items()}
    joints = meta["joints"]
    channels = dict.fromkeys(name.rsplit(".", 1)[0] for name in table.column_names if name != "t")
    series = {"t": table.column("t").to_numpy()}
    for ch in channels:
        series[ch] = np.column_stack([table.column(f"{ch}.{j}").to_numpy() for j in joints])
    return series, meta
