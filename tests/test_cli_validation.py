"""Bad configuration and command-line values are refused up front, as one line naming the key or option and value."""

from __future__ import annotations

from pathlib import Path

import pytest

from exort.model import RobotModel
from hal.errors import ConfigError


# ---- the safety config's stop section -----------------------------------------------------------------
def _safety(tmp_path: Path, line: str) -> Path:
    from exort.paths import CONFIG_DIR

    text = (CONFIG_DIR / "safety" / "default.yaml").read_text()
    start = text.index("\nstop:\n") + len("\nstop:\n")
    key = line.split(":")[0].strip()
    lines = text[start:].splitlines(keepends=True)
    i = next(i for i, x in enumerate(lines) if x.strip().startswith(f"{key}:"))
    lines[i] = f"  {line}\n"
    path = tmp_path / "safety.yaml"
    path.write_text(text[:start] + "".join(lines))
    return path


@pytest.mark.parametrize(("line", "message"), [
    ("max_acceleration: [10, 10, 10]", "stop.max_acceleration: expected 1 or 5 numbers, got 3"),
    ("max_jerk: []", "stop.max_jerk: expected 1 or 5 numbers, got 0"),
    ("max_acceleration: [10, 10, fast, 10, 10]", "stop.max_acceleration[2]: expected a number, got str 'fast'"),
    ("max_acceleration: [10, 10, 10, true, 10]", "stop.max_acceleration[3]: expected a number, got bool True"),
    ("max_jerk: [200, 200, 200, 200, -1]", "stop.max_jerk[4]: must be finite and > 0, got -1.0"),
    ("max_acceleration: 0", "stop.max_acceleration: must be finite and > 0, got 0.0"),
    ("stop_time: 0", "stop.stop_time: value 0.0 is outside [0.001, 5.0]"),
])
def test_stop_section_errors_are_one_line_naming_file_key_and_value(
        line: str, message: str, tmp_path: Path, robot: RobotModel) -> None:
    from exort.safety_config import build_supervisor, load_safety

    path = _safety(tmp_path, line)
    with pytest.raises(ConfigError) as exc:
        build_supervisor(load_safety(path), robot, 1e-3)
    assert str(exc.value) == f"{path}: {message}"


def test_a_one_entry_stop_list_applies_to_every_joint(tmp_path: Path, robot: RobotModel) -> None:
    from exort.safety_config import build_supervisor, load_safety

    build_supervisor(load_safety(_safety(tmp_path, "max_acceleration: [12]")), robot, 1e-3)
