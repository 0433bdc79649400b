"""Compare controllers on one scenario: the paper's table (ISE, ITSE, CE, ACM) plus the chattering
columns, as Markdown, CSV and JSON, and the paper's figures. The rows are designed under a protocol
(``exort.research.rows``); each row's floor F* of its ideal motion and the excess X = ISE/F* − 1 stand
beside the paper's indices. Offline work, lockstep.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from exort.controllers import controller_names, make_controller
from exort.controllers.base import Controller
from exort.model import RobotModel, load_robot
from exort.research.metrics import INDEX_NAMES, tracking_indices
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


@dataclass
class Comparison:
    """Results and indices of every controller on one scenario."""

    scenario: Scenario
    results: list[SimResult]
    indices: dict[str, dict[str, float]]
    floors: dict[str, float | None]
    protocol: str

    def to_json(self) -> dict[str, Any]:
        """``{"scenario": .., "controllers": {NAME: {ISE, ITSE, CE, ACM, TV, ..., "diverged"}}}``.

        A diverged run's indices are null: a truncated run's integrals would flatter it.
        """
        rows: dict[str, Any] = {}
        for r in self.results:
            vals = self.indices[r.controller]
            row: dict[str, Any] = {k: (None if r.diverged or not math.isfinite(v) else v) for k, v in vals.items()}
            row["diverged"] = r.diverged
            row["wall_s"] = r.wall_s
            row.update(self.excess(r))
            rows[r.controller] = row
        return {"scenario": self.scenario.name, "source": self.scenario.source, "protocol": self.protocol,
                "controllers": rows}

    def excess(self, r: SimResult) -> dict[str, float | None]:
        """``F*`` (the row's ideal-motion floor, rad²·s) and ``X`` = ISE/F* − 1; null where undefined."""
        floor, ise = self.floors.get(r.controller), self.indices[r.controller]["ISE"]
        ok = floor is not None and floor > 0 and not r.diverged and math.isfinite(ise)
        return {"F*": floor, "X": ise / floor - 1.0 if ok and floor else None}

    def markdown(self) -> str:
        head = "| Controller | " + " | ".join(INDEX_NAMES) + " | F* | X | diverged |"
        lines = [head, "|" + "---|" * (len(INDEX_NAMES) + 4)]
        for r in self.results:
            vals = self.indices[r.controller]
            cells = ["—" if r.diverged else _fmt(vals[k]) for k in INDEX_NAMES]
            cells += ["—" if v is None else _fmt(v) for v in self.excess(r).values()]
            lines.append(f"| {r.controller} | " + " | ".join(cells) + f" | {'yes' if r.diverged else 'no'} |")
        return "\n".join(lines) + "\n"


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "n/a"
    return f"{v:.4g}" if abs(v) < 1e5 else f"{v:.4e}"


def run_comparison(scenario: Scenario, controllers: list[str], robot: RobotModel | None = None,
                   progress: bool = True, *, bandwidth_hz: float | None = None,
                   protocol: str | None = None) -> Comparison:
    """Simulate each controller (name or path) on the scenario, its row designed under the protocol
    (``exort.research.rows``), and compute the indices."""
    robot = robot or load_robot()
    rows = design_rows(scenario, controllers, robot, bandwidth_hz=bandwidth_hz, protocol=protocol)
    results = [simulate(scenario, _controller(row, robot), robot, progress=progress) for row in rows]
    indices = {r.controller: tracking_indices(r.t, r.q, r.q_d, r.tau) for r in results}
    floors = {r.controller: row.floor for r, row in zip(results, rows, strict=True)}
    return Comparison(scenario, results, indices, floors, protocol_label(bandwidth_hz, protocol))


def _controller(row: Row, robot: RobotModel) -> Controller:
    """The row's controller, built with its protocol's overrides."""
    return make_controller(row.config, robot, row.overrides)


def write_outputs(cmp: Comparison, out_dir: Path | None, json_path: Path | None) -> list[Path]:
    """Write table.md, table.csv and the figures into ``out_dir``, and the JSON summary."""
    from exort.research.figures import plot_diagnostics, plot_tracking

    written: list[Path] = []
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        md = out_dir / "table.md"
        md.write_text(f"# {cmp.scenario.name}: {cmp.scenario.description}\n\nProtocol: {cmp.protocol}\n\n"
                      + cmp.markdown())
        csv_path = out_dir / "table.csv"
        with csv_path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["controller", *INDEX_NAMES, "F*", "X", "diverged"])
            for r in cmp.results:
                w.writerow([r.controller, *(cmp.indices[r.controller][k] for k in INDEX_NAMES),
                            *cmp.excess(r).values(), r.diverged])
        written += [md, csv_path]
        written += plot_tracking(cmp.results, out_dir)
        surface = [r for r in cmp.results if r.controller in SURFACE_ROWS] or cmp.results
        written += plot_diagnostics(surface, out_dir, [k for k in DIAGNOSTIC_FIGURES if k in ("s", "sigma")])
        written += plot_diagnostics(cmp.results, out_dir, [k for k in DIAGNOSTIC_FIGURES if k not in ("s", "sigma")])
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(cmp.to_json(), indent=2) + "\n")
        written.append(json_path)
    return written
