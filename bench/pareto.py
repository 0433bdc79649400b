"""ISE against torque TV for every row over a gain scale of ¼ to 8 (issue 16's Pareto fronts), as data.

Each row's feedback gains are multiplied by one scale c ∈ ``SCALES`` and nothing else changes: the reaching
gains K₁, K₂ of the sliding-mode rows (with the ELM's bounds, so that the adaptive range moves with them),
k_s and k_r of ASMC-FNN, kp and kd of PD + g and computed torque. Surfaces, poles and laws stay the
protocol's. For each protocol (``as_configured``: the shipped configs; ``paper``: ``--protocol paper``),
scenario and row, one CSV line per scale: ISE, ISE_5, PEAK_E5, TV, SATURATED, failed (or ``refused`` when a
baseline refuses the scaled gain, see ``exort.controllers.baselines``). Then, per protocol and scenario, each
row's non-dominated points (lower ISE and lower TV) on stdout. No plots: the CSV is what a plot is made from.

Run: ``.venv/bin/python bench/pareto.py [--out FILE] [--scenarios paper_s1,paper_s2] [--protocols ...]``.
Eight rows × six scales per protocol and scenario.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Any

import numpy as np

from exort.config import read_yaml
from exort.controllers import controller_config_path, make_controller
from exort.model import RobotModel, load_robot
from exort.research.compare import BASELINES, PAPER_ROWS
from exort.research.robust import run_indices
from exort.research.rows import design_rows
from exort.research.scenario import load_scenario
from exort.research.simulate import simulate
from hal.errors import ConfigError

SCALES = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
GAIN_KEYS = {"sliding_mode": ("k1", "k2"), "fnn": ("k_s", "k_r"), "pd_gravity": ("kp", "kd"),
             "computed_torque": ("kp", "kd")}
ELM_KEYS = ("k1_min", "k1_max", "k2_min", "k2_max")
COLUMNS = ("ISE", "ISE_5", "PEAK_E5", "TV", "SATURATED")


def scaled(kind: str, params: dict[str, Any], c: float) -> dict[str, Any]:
    """``params`` with the row's feedback gains (``GAIN_KEYS``, and the ELM's bounds) times ``c``."""
    out = dict(params)
    for k in GAIN_KEYS[kind]:
        out[k] = (np.asarray(out[k], dtype=float) * c).tolist()
    if isinstance(out.get("elm"), dict):
        out["elm"] = dict(out["elm"])
        for k in ELM_KEYS:
            if k in out["elm"]:
                out["elm"][k] = (np.asarray(out["elm"][k], dtype=float) * c).tolist()
    return out


def front(points: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    """The (scale, ISE, TV) points no other point beats on both ISE and TV, by rising TV."""
    return sorted((p for p in points if not any(q[1] <= p[1] and q[2] <= p[2] and q != p for q in points)),
                  key=lambda p: p[2])


def sweep_row(scenario_name: str, protocol: str, name: str, robot: RobotModel) -> list[dict[str, Any]]:
    """One CSV record per scale for row ``name`` on the scenario under the protocol."""
    sc = load_scenario(scenario_name)
    row = design_rows(sc, [name], robot, protocol="paper" if protocol == "paper" else None)[0]
    cfg = read_yaml(controller_config_path(row.config))
    kind, params = str(cfg["type"]), dict(cfg["params"], **(row.overrides or {}))
    records = []
    for c in SCALES:
        rec: dict[str, Any] = {"protocol": protocol, "scenario": sc.name, "row": name, "scale": c}
        try:
            ctl = make_controller(row.config, robot, scaled(kind, params, c))
        except ConfigError:
            records.append(dict(rec, status="refused"))
            continue
        r = simulate(sc, ctl, robot)
        ix = run_indices(sc, r, robot)
        status = "diverged" if r.diverged else "failed" if ix["failed"] else "ok"
        records.append(dict(rec, status=status, **{k: ix[k] for k in COLUMNS}))
    return records


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("out/pareto.csv"))
    p.add_argument("--scenarios", default="paper_s1,paper_s2")
    p.add_argument("--protocols", default="as_configured,paper")
    args = p.parse_args()
    robot = load_robot()
    records = []
    for protocol in args.protocols.split(","):
        for scenario in args.scenarios.split(","):
            print(f"## {protocol}, {scenario}: (scale, ISE, TV) on the front, ok runs only", flush=True)
            for name in (*PAPER_ROWS, *BASELINES):
                recs = sweep_row(scenario, protocol, name, robot)
                records += recs
                ok = [(r["scale"], r["ISE"], r["TV"]) for r in recs if r["status"] == "ok"]
                shown = ", ".join(f"({c:g}, {i:.3g}, {t:.3g})" for c, i, t in front(ok))
                bad = [f"{r['scale']:g}: {r['status']}" for r in recs if r["status"] != "ok"]
                print(f"- {name}: {shown or 'none'}" + (f"; {', '.join(bad)}" if bad else ""), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as fh:
        w = csv.DictWriter(fh, ["protocol", "scenario", "row", "scale", "status", *COLUMNS])
        w.writeheader()
        w.writerows(records)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
