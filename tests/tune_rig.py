"""A small ``exort tune`` for the tuning tests: two short scenarios, 1 + 2 × 5 trials, seed 1."""

from __future__ import annotations

from pathlib import Path

from exort.paths import CONFIG_DIR

POPULATION, GENERATIONS = 5, 2
BUDGET = 1 + POPULATION * GENERATIONS


def short_scenarios(folder: Path) -> list[str]:
    """Scenarios 1 and 2 cut to 0.2 s (two steps for the pruner)."""
    paths = []
    for name in ("paper_s1", "paper_s2"):
        path = folder / f"{name}.yaml"
        path.write_text((CONFIG_DIR / "scenarios" / f"{name}.yaml").read_text().replace("duration: 20.0",
                                                                                           "duration: 0.2"))
        paths.append(str(path))
    return paths


def tune_args(scenarios: list[str], out: Path, *extra: str) -> list[str]:
    return ["tune", *scenarios, "--controller", "dsmc", "--population", str(POPULATION), "--generations",
            str(GENERATIONS), "--seed", "1", "--workers", "2", "--out", str(out), *extra]
