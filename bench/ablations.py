"""Issue 16's ablations of one sliding-mode config: one feature changed at a time, everything else as shipped.

Variants of CONTROLLER (default ``adtsmc_exp``; a name or a YAML path):

- ``as_is``: the config itself;
- ``no_exp``: the exponential term off (``exponential: false``);
- ``gamma_0.6``, ``gamma_1``, ``gamma_1.3``: the terminal exponent γ (a variant equal to ``as_is`` is skipped);
- ``const_min``, ``const_max``: the ELM off, constant K₁, K₂ at the ELM's lower bounds (where it starts) or at
  its upper bounds (the most it may reach), so that adaptation is compared with both ends of its range;
- with an ELM that learns the disturbance (``elm.disturbance_rate`` > 0), ``gains_only`` (it adapts the gains
  and learns nothing, ``disturbance_rate: 0``) and ``disturbance_only`` (it learns the disturbance, its gains
  held at their lower bounds), which split the ELM's two outputs.

Scenarios: S1, S2, and the family's step-load, payload and model-error members (training and held-out). Each
cell is ``exort compare``'s ISE, ISE_5, PEAK_E5 and TV (``exort.research.robust.run_indices``), printed as a
Markdown table, one line per scenario and variant, then each variant's ratio to ``as_is`` (geometric mean
over the scenarios) per index. A ratio within ±2 % of 1 is marked as no measurable difference.

Run: ``.venv/bin/python bench/ablations.py [CONTROLLER]``. About 80 simulations of 15-20 s.
"""

from __future__ import annotations

import argparse
import copy
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from exort.config import read_yaml
from exort.controllers import controller_config_path, make_controller
from exort.model import load_robot
from exort.research.robust import run_indices
from exort.research.scenario import Scenario, load_scenario
from exort.research.simulate import simulate

INDICES = ("ISE", "ISE_5", "PEAK_E5", "TV")
MEMBERS = ("0", "5", "v0", "1", "6", "v1", "2", "7", "v2")  # step load, payload, model error
NOTHING = 0.02


def variants(params: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The ablated parameter sets of the module docstring, keyed by variant name."""
    out = {"as_is": params}
    if params.get("exponential", False):
        off = copy.deepcopy(params)
        off["exponential"] = False
        off.pop("k3", None)
        out["no_exp"] = off
    for g in (0.6, 1.0, 1.3):
        if not math.isclose(float(params.get("gamma", 1.0)), g):
            out[f"gamma_{g:g}"] = dict(params, gamma=g)
    if params.get("gains") == "elm":
        elm = params["elm"]
        for end in ("min", "max"):
            const = {k: v for k, v in params.items() if k not in ("gains", "elm")}
            const.update(gains="constant", k1=elm[f"k1_{end}"], k2=elm[f"k2_{end}"])
            out[f"const_{end}"] = const
        if elm.get("disturbance_rate", 0.0) > 0.0:
            out["gains_only"] = dict(params, elm=dict(elm, disturbance_rate=0.0))
            out["disturbance_only"] = dict(params, elm=dict(elm, k1_max=elm["k1_min"], k2_max=elm["k2_min"]))
    return out


def write_variants(source: Path, folder: Path) -> list[str]:
    """Each variant as ``folder/<variant>.yaml`` (its row's name in the comparison); the paths."""
    cfg = read_yaml(source)
    paths = []
    for name, params in variants(dict(cfg["params"])).items():
        path = folder / f"{name}.yaml"
        path.write_text(yaml.safe_dump(dict(cfg, params=params), sort_keys=False, allow_unicode=True))
        paths.append(str(path))
    return paths


def scenarios() -> list[Scenario]:
    return [load_scenario("paper_s1"), load_scenario("paper_s2"),
            *(load_scenario(f"rehab_family#{m}") for m in MEMBERS)]


def summary(table: dict[str, dict[str, dict[str, float]]]) -> list[str]:
    """Per variant, the geometric-mean ratio of each index to ``as_is`` over the scenarios."""
    lines = ["| variant | " + " | ".join(f"{k} / as_is" for k in INDICES) + " | failed runs |",
             "|---" * (len(INDICES) + 2) + "|"]
    names = next(iter(table.values())).keys()
    for v in names:
        cells = []
        for k in INDICES:
            r = [table[s][v][k] / table[s]["as_is"][k] for s in table
                 if not table[s][v]["failed"] and table[s]["as_is"][k] > 0 and np.isfinite(table[s][v][k])]
            g = float(np.exp(np.mean(np.log(r)))) if r else float("nan")
            cells.append(f"{g:.3g}" + (" (none)" if abs(g - 1.0) <= NOTHING and v != "as_is" else ""))
        failed = sum(bool(table[s][v]["failed"]) for s in table)
        lines.append(f"| {v} | " + " | ".join(cells) + f" | {failed} |")
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("controller", nargs="?", default="adtsmc_exp")
    args = p.parse_args()
    robot = load_robot()
    table: dict[str, dict[str, dict[str, float]]] = {}
    print("| scenario | variant | " + " | ".join(INDICES) + " | failed |")
    print("|---" * (len(INDICES) + 3) + "|")
    with tempfile.TemporaryDirectory() as tmp:
        paths = write_variants(controller_config_path(args.controller), Path(tmp))
        for sc in scenarios():
            table[sc.name] = {}
            for path in paths:
                r = simulate(sc, make_controller(path, robot), robot)
                row = table[sc.name][Path(path).stem] = run_indices(sc, r, robot)
                cells = [f"{row[k]:.4g}" for k in INDICES]
                print(f"| {sc.name} | {Path(path).stem} | " + " | ".join(cells)
                      + f" | {'yes' if row['failed'] else 'no'} |", flush=True)
    print()
    print("\n".join(summary(table)))


if __name__ == "__main__":
    main()
