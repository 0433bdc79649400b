"""docs/reproduction.md tells the truth about the paper protocol's configs (``configs/controllers/paper/``):
the rows share the paper's surface parameters, and the doc's scenario-1 table is what a fresh run of them
gives."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from exort.config import read_yaml
from exort.controllers import controller_config_path
from exort.model import RobotModel
from exort.research.compare import PAPER_ROWS
from exort.research.metrics import tracking_indices
from exort.research.rows import PAPER_DIR
from exort.research.scenario import load_scenario
from exort.research.simulate import simulate

DOC = Path(__file__).resolve().parent.parent / "docs" / "reproduction.md"


def _params(name: str) -> dict[str, object]:
    return dict(read_yaml(controller_config_path(PAPER_DIR / f"{name}.yaml"))["params"])


def test_every_row_shares_the_paper_surface_parameters() -> None:
    """Fairness: α₁ = 1.5 everywhere, α₂ = 0.75 on the dynamic rows, γ = 1.3 on the terminal ones."""
    for name in PAPER_ROWS:
        p = _params(name)
        assert p["alpha1"] == 1.5, name
        if p.get("law") == "dynamic":
            assert p["alpha2"] == 0.75, name
            assert p["gamma"] == (1.3 if name in ("dtsmc_exp", "adtsmc_exp") else 1.0), name
    assert _params("dsmc").get("exponential", False) is False
    assert all(_params(n)["exponential"] is True for n in ("dsmc_exp", "dtsmc_exp", "adtsmc_exp"))
    assert _params("adtsmc_exp")["gains"] == "elm" and _params("dtsmc_exp").get("gains", "constant") == "constant"


def _doc_table(scenario: str) -> dict[str, dict[str, float]]:
    """The 'ours' rows of the doc's table for a scenario: {controller: {ISE, ITSE, CE, TV}}."""
    text = DOC.read_text()
    m = re.search(rf"<!-- table {scenario} -->(.*?)<!-- /table -->", text, re.S)
    assert m, f"no table for {scenario} in {DOC}"
    rows = {}
    for line in m.group(1).strip().splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        name = cells[0].strip("`")
        rows[name] = {k: float(cells[i]) for i, k in ((1, "ISE"), (2, "ITSE"), (3, "CE"), (4, "TV"))}
    return rows


def test_doc_scenario_1_table_matches_a_fresh_run(robot: RobotModel) -> None:
    table = _doc_table("paper_s1")
    assert set(PAPER_ROWS) <= set(table)
    sc = load_scenario("paper_s1")
    for name in PAPER_ROWS:
        r = simulate(sc, str(PAPER_DIR / f"{name}.yaml"), robot)
        ix = tracking_indices(r.t, r.q, r.q_d, r.tau)
        for key in ("ISE", "ITSE", "CE", "TV"):
            assert ix[key] == pytest.approx(table[name][key], rel=2e-3), f"{name} {key}"
