"""The research figures read without a key: a joint's human name and the quantity in the title, units on
the axes, the legend beside the traces; and ``exort simulate`` keeps its figures apart from ``exort compare``'s."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exort.cli import main
from exort.paths import CONFIG_DIR
from exort.research.figures import diagnostics_figure, tracking_figure
from exort.research.simulate import SimResult

NAMES = ["shoulder_flexion", "shoulder_abduction", "shoulder_rotation", "elbow_flexion", "forearm_pronation"]


def _result(name: str, phase: float) -> SimResult:
    t = np.linspace(0.0, 2.0, 201)
    q = np.sin(t[:, None] + phase + np.arange(5))
    return SimResult(name, "s1", t, q, np.cos(q), q + 0.01, np.cos(q), 3.0 * q, {"s": 0.1 * q})


def _legend_clear_of_axes(fig: object) -> bool:
    fig.canvas.draw()  # type: ignore[attr-defined]
    legend = fig.legends[0].get_window_extent()  # type: ignore[attr-defined]
    return not any(legend.overlaps(ax.get_window_extent()) for ax in fig.axes)  # type: ignore[attr-defined]


@pytest.mark.parametrize(("kind", "what", "unit"), [("x", "position", "[rad]"), ("u", "torque", "[N·m]"),
                                                    ("e", "tracking error", "[rad]")])
def test_a_tracking_figure_names_the_joint_and_the_unit(kind: str, what: str, unit: str) -> None:
    fig = tracking_figure([_result("pd_gravity", 0.0), _result("smc", 0.3)], 3, NAMES[3], kind)
    ax = fig.axes[0]
    assert ax.get_title().startswith(f"Elbow flexion: {what}")
    assert unit in ax.get_ylabel() and "[s]" in ax.get_xlabel()
    assert _legend_clear_of_axes(fig)


def test_a_diagnostics_figure_titles_each_joint_and_keeps_the_legend_aside() -> None:
    fig = diagnostics_figure([_result("adtsmc_exp", 0.0)], "s", NAMES, joints=(2, 4))
    assert [ax.get_title(loc="left") for ax in fig.axes] == ["Shoulder rotation", "Forearm pronation"]
    assert all("[rad/s]" in ax.get_ylabel() for ax in fig.axes)
    assert _legend_clear_of_axes(fig)


def test_simulate_and_compare_write_to_their_own_folders(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = tmp_path / "short.yaml"
    text = (CONFIG_DIR / "scenarios" / "paper_s1.yaml").read_text()
    scenario.write_text(text.replace("name: paper_s1", "name: short").replace("duration: 20.0", "duration: 0.05"))
    monkeypatch.chdir(tmp_path)
    assert main(["compare", str(scenario), "--controllers", "pd_gravity,computed_torque", "--quiet"]) == 0
    compared = (tmp_path / "out" / "short" / "x3.png").read_bytes()
    assert main(["simulate", str(scenario), "--controller", "pd_gravity", "--quiet"]) == 0
    assert (tmp_path / "out" / "short" / "x3.png").read_bytes() == compared
    assert (tmp_path / "out" / "simulate_short" / "pd_gravity" / "x3.png").is_file()
