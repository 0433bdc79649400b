"""The shipped configs are package data: found through importlib.resources, by bare name or by their
``configs/...`` path from any folder; ``exort --version`` reads the distribution's metadata."""

from __future__ import annotations

from importlib.metadata import version
from pathlib import Path

import pytest

from drivers.can_motor.config import DEFAULT_EDS
from exort.cli import main
from exort.paths import CONFIG_DIR, DEFAULT_ROBOT, resolve


def test_the_shipped_tree_is_inside_the_package() -> None:
    import exort

    assert CONFIG_DIR.parent == Path(exort.__file__).parent
    assert DEFAULT_ROBOT.is_file() and (DEFAULT_ROBOT.parent / "exo5.urdf").is_file()
    assert DEFAULT_EDS.is_file()


def test_a_configs_path_resolves_from_any_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    shipped = CONFIG_DIR / "scenarios" / "paper_s1.yaml"
    assert resolve("configs/scenarios/paper_s1.yaml", "scenarios") == shipped
    assert resolve(Path("configs/scenarios/paper_s1.yaml"), "scenarios") == shipped
    for given in ("./configs/scenarios/paper_s1.yaml", "configs/scenarios/../scenarios/paper_s1.yaml",
                  "configs/scenarios/nosuch.yaml", "other/scenarios/paper_s1.yaml"):
        assert resolve(given, "scenarios") == Path(given)  # a path from here, outside the tree, or missing
    mine = tmp_path / "configs" / "scenarios" / "paper_s1.yaml"
    mine.parent.mkdir(parents=True)
    mine.write_text("name: mine\n")
    assert resolve("configs/scenarios/paper_s1.yaml", "scenarios") == Path("configs/scenarios/paper_s1.yaml")


def test_version_prints_the_distributions(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"exort {version('exort')}\n"
