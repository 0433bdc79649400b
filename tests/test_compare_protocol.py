"""The row design of ``exort compare``: as configured, ``--protocol paper`` and ``--bandwidth HZ``, and
the F* and X columns of its JSON."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exort.controllers.design import first_order_floor
from exort.model import RobotModel
from exort.research.compare import run_comparison
from exort.research.rows import PAPER_DIR, design_rows
from exort.research.scenario import load_scenario


def test_without_a_protocol_every_row_runs_its_config(robot: RobotModel) -> None:
    sc = load_scenario("paper_s1")
    rows = design_rows(sc, ["adtsmc_exp", "configs/controllers/pd_gravity.yaml"], robot)
    assert [(r.config, r.overrides) for r in rows] == [("adtsmc_exp", None),
                                                      ("configs/controllers/pd_gravity.yaml", None)]


def test_the_paper_protocol_runs_the_paper_configs_and_the_baselines_as_shipped(robot: RobotModel) -> None:
    rows = design_rows(load_scenario("paper_s1"), ["dtsmc_exp", "pd_gravity"], robot, protocol="paper")
    assert rows[0].config == str(PAPER_DIR / "dtsmc_exp.yaml") and rows[0].overrides is None
    assert rows[1].config == "pd_gravity"


@pytest.mark.parametrize("hz", [1.0, 10.0])
def test_bandwidth_puts_every_row_on_the_floor_of_that_bandwidth(robot: RobotModel, hz: float) -> None:
    sc = load_scenario("paper_s2")
    names = ["smc", "dsmc", "computed_torque", "pd_gravity", "asmc_fnn"]
    rows = design_rows(sc, names, robot, bandwidth_hz=hz)
    ref = sc.reference.sample(0.0)
    target = first_order_floor(sc.q0 - ref.q, np.full(5, 2 * math.pi * hz))
    for name, row in zip(names, rows, strict=True):
        assert row.floor == pytest.approx(target, rel=1e-6), name
    assert rows[0].overrides is not None
    assert rows[0].overrides["alpha1"] == pytest.approx([2 * math.pi * hz] * 5)


def test_json_gives_the_floor_and_the_excess(robot: RobotModel) -> None:
    sc = load_scenario("paper_s1").replace(duration=0.5)
    data = run_comparison(sc, ["dsmc", "pd_gravity"], robot, progress=False, bandwidth_hz=2.0).to_json()
    assert data["protocol"].startswith("bandwidth 2 Hz")
    for row in data["controllers"].values():
        assert row["F*"] > 0 and row["X"] == pytest.approx(row["ISE"] / row["F*"] - 1.0)
