"""Issue 16's targets for one controller against the shipped ``pd_gravity``, on every scenario they name.

For each scenario (the paper's two, every training and held-out member of ``rehab_family``): the candidate's
and PD + g's ISE, PEAK_E5, ISE_5, TV, SATURATED, RECOVERY and failure, as ``exort compare --json`` computes them
(``exort.research.compare.run_comparison``), and one mark per target:

- ``ok``: not failed; ``ise``: ISE ≤ PD's and PEAK_E5 ≤ PD's; ``ise5``: ISE_5 ≤ ½ PD's (disturbed or uncertain
  scenarios only: S2 and the step-load, payload and model-error members); ``tv``: TV ≤ 2 × PD's;
  ``sat``: SATURATED ≤ 1 %; ``rec``: RECOVERY ≤ 1 s (step-load scenarios only).

A dash is a target that does not apply. The last line counts the scenarios that meet each target.

Run: ``.venv/bin/python bench/issue16_targets.py [CONTROLLER] [--json FILE] [--baseline FILE] [--scenarios
LIST]`` (default ``adtsmc_exp``; a config name or path). About two simulations a scenario, 17 scenarios;
``--baseline`` takes PD + g's rows from an earlier ``--json`` of this script instead of running them again;
``--scenarios`` replaces the 17 by a comma-separated list of scenario names or files (``FILE#validation``:
a family file's validation members, e.g. a copy of ``rehab_family.yaml`` with another ``seed``).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from exort.model import load_robot
from exort.research.compare import run_comparison
from exort.research.robust import BASELINE, ISE5_FACTOR, SATURATED_BUDGET, TV_FACTOR, disturbed
from exort.research.scenario import Scenario, load_scenario, load_scenarios

TARGETS = ("ok", "ise", "ise5", "tv", "sat", "rec")


def scenarios(names: str | None = None) -> list[Scenario]:
    """S1, S2, the family's training members and its held-out members; or the scenarios of ``names``."""
    if names:
        return [sc for name in names.split(",") for sc in load_scenarios(name)]
    return [load_scenario("paper_s1"), load_scenario("paper_s2"), *load_scenarios("rehab_family"),
            *load_scenarios("rehab_family#validation")]


def marks(sc: Scenario, cand: dict[str, Any], base: dict[str, Any]) -> dict[str, str]:
    """One mark per target (``TARGETS``): yes, NO, or a dash where the target does not apply."""
    def le(a: float | None, b: float | None, factor: float = 1.0) -> bool:
        return a is not None and b is not None and a <= factor * b

    def mark(v: bool) -> str:
        return "yes" if v else "NO"

    rec = cand["RECOVERY"]
    return {
        "ok": mark(not cand["failed"]),
        "ise": mark(le(cand["ISE"], base["ISE"]) and le(cand["PEAK_E5"], base["PEAK_E5"])),
        "ise5": mark(le(cand["ISE_5"], base["ISE_5"], ISE5_FACTOR)) if disturbed(sc) else "–",
        "tv": mark(le(cand["TV"], base["TV"], TV_FACTOR)),
        "sat": mark(cand["SATURATED"] is not None and cand["SATURATED"] <= SATURATED_BUDGET),
        "rec": ("–" if sc.step_start is None else mark(rec is not None and math.isfinite(rec) and rec <= 1.0)),
    }


def _f(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3g}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("controller", nargs="?", default="adtsmc_exp")
    p.add_argument("--json", type=Path, help="write every scenario's two rows here")
    p.add_argument("--baseline", type=Path, help="an earlier --json whose PD + g rows to reuse")
    p.add_argument("--scenarios", help="comma-separated scenario names or files instead of the 17")
    args = p.parse_args()
    cached = {} if args.baseline is None else json.loads(args.baseline.read_text())
    robot = load_robot()
    out: dict[str, Any] = {}
    met = dict.fromkeys(TARGETS, 0)
    applies = dict.fromkeys(TARGETS, 0)
    print(f"| scenario | ISE cand / PD | PEAK_E5 | ISE_5 | TV | SAT % | RECOVERY s | {' | '.join(TARGETS)} |")
    print("|---" * (7 + len(TARGETS)) + "|")
    for sc in scenarios(args.scenarios):
        rows = {BASELINE: cached[sc.name]["rows"][BASELINE]} if sc.name in cached else {}
        names = [args.controller] if rows else [BASELINE, args.controller]
        rows.update(run_comparison(sc, names, robot, progress=False).to_json()["controllers"])
        base, cand = rows[BASELINE], rows[next(k for k in rows if k != BASELINE)]
        m = marks(sc, cand, base)
        for k, v in m.items():
            applies[k] += v != "–"
            met[k] += v == "yes"
        sat = [None if r["SATURATED"] is None else 100 * r["SATURATED"] for r in (cand, base)]
        pair = [f"{_f(cand[k])} / {_f(base[k])}" for k in ("ISE", "PEAK_E5", "ISE_5", "TV")]
        print(f"| {sc.name} | {' | '.join(pair)} | {_f(sat[0])} / {_f(sat[1])} | "
              f"{_f(cand['RECOVERY'])} / {_f(base['RECOVERY'])} | {' | '.join(m.values())} |", flush=True)
        out[sc.name] = {"description": sc.description, "marks": m, "rows": rows}
    print("| met | | | | | | | " + " | ".join(f"{met[k]}/{applies[k]}" for k in TARGETS) + " |")
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
