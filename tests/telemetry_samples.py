"""Synthetic control-loop samples for the telemetry tests (the loop's layout, plausible values)."""

from __future__ import annotations

import numpy as np

from exort.telemetry.ring import Ring, SampleLayout, loop_layout, run_state_code

JOINTS = ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation", "elbow_flexion", "forearm_pronation")
DIAGNOSTICS = {"s": 5, "sigma": 5, "K1": 5, "K2": 5}
DT = 1e-3


def elbow_session_yaml(name: str, exercise: str, more_exercises: str = "") -> str:
    """A therapy session file (deg) whose first exercise ``exercise`` takes the elbow from 30° to 60° and back
    twice (hold and rest 0.3 s), followed by ``more_exercises`` (YAML list items, indented as the first)."""
    return f"""\
name: {name}
units: deg
exercises:
  - name: "{exercise}"
    kind: point_to_point
    repetitions: 2
    rest: 0.3
    start: {{elbow_flexion: 30}}
    targets:
      - {{posture: {{elbow_flexion: 60}}, hold: 0.3}}
{more_exercises}"""


def layout() -> SampleLayout:
    return loop_layout(JOINTS, DIAGNOSTICS)


def rows(lay: SampleLayout, start: int, count: int, *, state: str = "RUNNING", exercise: int = 0) -> np.ndarray:
    """``count`` rows of cycles ``start``..; the arm follows a slow sine, run state ``state``."""
    out = np.zeros((count, lay.width))
    cyc = np.arange(start, start + count, dtype=float)
    t = cyc * DT
    phase = np.outer(t, np.ones(len(JOINTS))) + np.arange(len(JOINTS))
    q_d = 0.5 + 0.4 * np.sin(phase)
    q = q_d + 0.001 * np.cos(phase)
    for name, value in (
        ("cycle", cyc), ("t", t), ("stamp", t), ("run_state", run_state_code(state)),
        ("exercise", exercise), ("repetition", np.floor(t / 2.0)), ("lateness", 2e-5), ("time.control", 3e-5),
        ("q", q), ("q_d", q_d), ("dq", 0.4 * np.cos(phase)), ("dq_d", 0.4 * np.cos(phase)), ("e", q - q_d),
        ("tau", 2.0 * np.sin(phase)), ("tau_limit", 10.0), ("diag.sigma", q - q_d),
    ):
        lay.view(out, name)[:] = np.reshape(value, (count, -1)) if np.ndim(value) else value
    return out


def push_rows(ring: Ring, block: np.ndarray) -> None:
    for r in block:
        ring.push(r)
