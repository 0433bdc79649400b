"""The paper's two comparison tables, as ``exort compare`` prints them, to the last printed digit.

The fixtures are the Markdown table lines of ``exort compare configs/scenarios/paper_s1.yaml --protocol paper``
and of ``paper_s2.yaml``. A change of the loop, the reference or the plant that moves any digit of them fails here.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from exort.model import RobotModel
from exort.research.compare import default_controllers, run_comparison
from exort.research.scenario import load_scenario

FIXTURES = Path(__file__).parent / "fixtures"


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["paper_s1", "paper_s2"])
def test_compare_prints_the_paper_table_digit_for_digit(scenario: str, robot: RobotModel) -> None:
    expected = (FIXTURES / f"{scenario}_table.md").read_text().splitlines()
    cmp = run_comparison(load_scenario(scenario), default_controllers(), robot, progress=False, protocol="paper")
    assert cmp.markdown().splitlines() == expected
