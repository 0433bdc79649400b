"""Compare controllers on one scenario: the paper's table (ISE, ITSE, CE, ACM) plus the chattering,
effort and failure columns (``exort.research.metrics``), as Markdown, CSV and JSON, the paper's figures,
and on request every row's trace as Parquet (``exort.research.traces``). Offline work, lockstep.

The rows are designed under a protocol (``exort.research.rows``): each row's floor F* of its ideal motion
and the excess X = ISE/F* − 1 stand beside the paper's indices.

The rows run in parallel, on local processes or a Dask or Ray cluster (``exort.research.executors``); each
row is a deterministic simulation, so the results do not depend on where it ran.

Every row carries ``failed`` (with the ``failure`` reason in JSON and CSV) beside ``diverged``. In the JSON
an undefined index is null and ``null_reasons`` says why; a diverged row's indices are all null.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exort.controllers import controller_names, make_controller
from exort.controllers.base import Controller
from exort.model import RobotModel, load_robot
from exort.progress import progress as progress_bar
from exort.research.executors import ExecutorSpec, run_tasks
from exort.research.metrics import INDEX_NAMES, RECOVERY_RAD, TRANSIENT_S, failure, tracking_indices
from exort.research.rows import Row, design_rows, protocol_label
from exort.research.scenario import Scenario
from exort.research.simulate import SimResult, simulate

#: the paper's six rows, in its order, then the practitioners' baselines
PAPER_ROWS = ("smc", "dsmc", "dsmc_exp", "dtsmc_exp", "adtsmc_exp", "asmc_fnn")
BASELINES = ("pd_gravity", "computed_torque")

#: diagnostics plotted when present (sliding surfaces and adaptive gains)
DIAGNOSTIC_FIGURES = ("s", "sigma", "K1", "K2")

#: the paper's figures 7-8 and 16-17 show s and σ of the three dynamic rows with the exponential term
SURFACE_ROWS = ("dsmc_exp", "dtsmc_exp", "adtsmc_exp")


def default_controllers() -> list[str]:
    """The paper's rows and the baselines that have a shipped config."""
    shipped = set(controller_names())
    return [c for c in (*PAPER_ROWS, *BASELINES) if c in shipped]


#: why an index is null in the JSON (or n/a in the tables), for the indices that can be undefined
NULL_REASONS = {
    "PEAK_E5": f"the run ends before {TRANSIENT_S:g} s",
    "ISE_5": f"the run ends before {TRANSIENT_S:g} s",
    "SETTLING": "the error never stays within 0.01 rad",
    "SATURATED": "no actuator limits given",
    "RECOVERY": f"not back within {RECOVERY_RAD:g} rad before the next step load or the end",
}

#: the columns after the indices, in the CSV and the Markdown table: the protocol's floor and excess, then status
EXCESS_COLUMNS = ("F*", "X")
STATUS_COLUMNS = ("failed", "diverged")


@dataclass
class Comparison:
    """Results, indices and failures of every controller on one scenario (``failures``: None or why the row
    failed, ``exort.research.metrics.failure``)."""

    scenario: Scenario
    results: list[SimResult]
    indices: dict[str, dict[str, float]]
    failures: dict[str, str | None]
    floors: dict[str, float | None]
    protocol: str
    sources: dict[str, str] = field(default_factory=dict)  # row name -> the controller name or path it ran
    joint_names: list[str] = field(default_factory=list)  # the robot's, in its order (figure titles)

    def row(self, r: SimResult) -> dict[str, Any]:
        """One row's JSON record: the indices (null where undefined, with ``null_reasons``), ``failed`` and
        its ``failure``, ``diverged`` and ``wall_s``. A diverged run's indices are all null: a truncated
        run's integrals would flatter it."""
        vals = self.indices[r.controller]
        row: dict[str, Any] = {}
        reasons: dict[str, str] = {}
        for k, v in vals.items():
            row[k] = None if r.diverged or not math.isfinite(v) else v
            if row[k] is None:
                reasons[k] = self._null_reason(k, r)
        failure = self.failures[r.controller]
        row.update(self.excess(r))
        row.update(failed=failure is not None, failure=failure, diverged=r.diverged, wall_s=r.wall_s)
        if reasons:
            row["null_reasons"] = reasons
        return row

    def _null_reason(self, key: str, r: SimResult) -> str:
        if r.diverged:
            return "diverged: the run was cut short"
        if key == "RECOVERY" and self.scenario.step_start is None:
            return "the scenario has no step loads"
        return NULL_REASONS.get(key, "not finite")

    def to_json(self) -> dict[str, Any]:
        """``{"scenario": .., "source": .., "description": .., "controllers": {NAME: row(...)}}`` (a family member's
        description lists its draws)."""
        rows = {r.controller: self.row(r) for r in self.results}
        sc = self.scenario
        return {"scenario": sc.name, "source": sc.source, "description": sc.description, "protocol": self.protocol,
                "controllers": rows}

    def excess(self, r: SimResult) -> dict[str, float | None]:
        """``F*`` (the row's ideal-motion floor, rad²·s) and ``X`` = ISE/F* − 1; null where undefined."""
        floor, ise = self.floors.get(r.controller), self.indices[r.controller]["ISE"]
        ok = floor is not None and floor > 0 and not r.diverged and math.isfinite(ise)
        return {"F*": floor, "X": ise / floor - 1.0 if ok and floor else None}

    def markdown(self) -> str:
        head = "| Controller | " + " | ".join((*INDEX_NAMES, *EXCESS_COLUMNS, *STATUS_COLUMNS)) + " |"
        lines = [head, "|" + "---|" * (len(INDEX_NAMES) + len(EXCESS_COLUMNS) + len(STATUS_COLUMNS) + 1)]
        for r in self.results:
            vals = self.indices[r.controller]
            cells = ["—" if r.diverged else _fmt(vals[k]) for k in INDEX_NAMES]
            cells += ["—" if v is None else _fmt(v) for v in self.excess(r).values()]
            status = ["yes" if self.failures[r.controller] else "no", "yes" if r.diverged else "no"]
            lines.append(f"| {r.controller} | " + " | ".join((*cells, *status)) + " |")
        return "\n".join(lines) + "\n"

    def write_csv(self, path: Path) -> Path:
        """One line per row: the indices (empty where null), ``failed``, ``diverged`` and ``failure``."""
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["controller", *INDEX_NAMES, *EXCESS_COLUMNS, *STATUS_COLUMNS, "failure"])
            for r in self.results:
                row = self.row(r)
                w.writerow([r.controller, *("" if row[k] is None else row[k] for k in (*INDEX_NAMES, *EXCESS_COLUMNS)),
                            row["failed"], row["diverged"], row["failure"] or ""])
        return path


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "n/a"
    return f"{v:.4g}" if abs(v) < 1e5 else f"{v:.4e}"


def run_comparison(scenario: Scenario, controllers: list[str], robot: RobotModel | None = None,
                   progress: bool = True, *, bandwidth_hz: float | None = None,
                   protocol: str | None = None, executor: ExecutorSpec | None = None) -> Comparison:
    """Simulate each controller (name or path) on the scenario, its row designed under the protocol
    (``exort.research.rows``), on ``executor`` (default: here, one row after another), and compute the
    indices. ``progress``: a bar over the rows' simulated time (``exort.progress``)."""
    robot = robot or load_robot()
    rows = design_rows(scenario, controllers, robot, bandwidth_hz=bandwidth_hz, protocol=protocol)
    results = _simulate_rows(scenario, rows, robot, executor or ExecutorSpec("local", 1), progress)
    sources = {r.controller: row.config for r, row in zip(results, rows, strict=True)}
    indices = {r.controller: tracking_indices(r.t, r.q, r.q_d, r.tau, robot.torque_peak, robot.torque_rate_limit,
                                              scenario.step_onsets) for r in results}
    failures = {r.controller: failure(r.t, r.q, r.q_d, r.tau, r.diverged) for r in results}
    floors = {r.controller: row.floor for r, row in zip(results, rows, strict=True)}
    return Comparison(scenario, results, indices, failures, floors, protocol_label(bandwidth_hz, protocol), sources,
                      list(robot.joint_names))


def _simulate_rows(scenario: Scenario, rows: list[Row], robot: RobotModel, spec: ExecutorSpec,
                   shown: bool) -> list[SimResult]:
    """Every row on the scenario, on ``spec``, with a bar over their simulated time when ``shown``."""
    if not shown:
        return _run_rows(scenario, rows, robot, spec, None)
    label = f"{'compare' if len(rows) > 1 else 'simulate'} {scenario.name}"
    with progress_bar(len(rows) * scenario.duration, label, unit=" s simulated", decimals=1) as bar:
        return _run_rows(scenario, rows, robot, spec, bar.update_to)


def _run_rows(scenario: Scenario, rows: list[Row], robot: RobotModel, spec: ExecutorSpec,
              done: Callable[[float], None] | None) -> list[SimResult]:
    """The rows' runs in row order; ``done(seconds simulated)`` every second of a row run here one after
    another, or as each row run elsewhere ends."""
    if spec.kind == "local" and spec.workers == 1:
        results = []
        for k, row in enumerate(rows):
            before = k * scenario.duration
            report = None if done is None else lambda t: done(before + t)  # noqa: B023 (called within this row)
            results.append(simulate(scenario, _controller(row, robot), robot, on_progress=report))
        return results
    by_index: dict[int, SimResult] = {}
    for i, result in run_tasks(_simulate_row, [(scenario, row, robot) for row in rows], spec):
        by_index[i] = result
        if done is not None:
            done(len(by_index) * scenario.duration)
    return [by_index[i] for i in range(len(rows))]


def _simulate_row(task: tuple[Scenario, Row, RobotModel]) -> SimResult:
    """One row's run (an executor's task: ``(scenario, row, robot)``)."""
    scenario, row, robot = task
    return simulate(scenario, _controller(row, robot), robot)


def _controller(row: Row, robot: RobotModel) -> Controller:
    """The row's controller, built with its protocol's overrides."""
    return make_controller(row.config, robot, row.overrides)


def write_traces(cmp: Comparison, traces_dir: Path, robot: RobotModel) -> list[Path]:
    """Every row's trace as ``<traces_dir>/<scenario>/<controller>.parquet`` (``exort.research.traces``)."""
    from exort.controllers import controller_config_path
    from exort.research.traces import write_trace

    folder = traces_dir / cmp.scenario.name
    return [write_trace(r, robot, folder / f"{r.controller}.parquet", cmp.scenario,
                        controller_config_path(cmp.sources.get(r.controller, r.controller)).read_text())
            for r in cmp.results]


def write_outputs(cmp: Comparison, out_dir: Path | None, json_path: Path | None) -> list[Path]:
    """Write table.md, table.csv and the figures into ``out_dir``, and the JSON summary."""
    from exort.research.figures import plot_diagnostics, plot_tracking

    written: list[Path] = []
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        md = out_dir / "table.md"
        md.write_text(f"# {cmp.scenario.name}: {cmp.scenario.description}\n\nProtocol: {cmp.protocol}\n\n"
                      + cmp.markdown())
        written += [md, cmp.write_csv(out_dir / "table.csv")]
        names = cmp.joint_names
        written += plot_tracking(cmp.results, out_dir, names)
        surface = [r for r in cmp.results if r.controller in SURFACE_ROWS] or cmp.results
        written += plot_diagnostics(surface, out_dir, [k for k in DIAGNOSTIC_FIGURES if k in ("s", "sigma")], names)
        written += plot_diagnostics(cmp.results, out_dir, [k for k in DIAGNOSTIC_FIGURES if k not in ("s", "sigma")],
                                    names)
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(cmp.to_json(), indent=2) + "\n")
        written.append(json_path)
    return written
