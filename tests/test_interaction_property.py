"""Property: over random simulated patients and modes, no interaction torque stays above the patient's
bound for longer than the monitor's window while the session runs (lockstep sessions on the simulator,
as ``exort run --fast`` builds them; the torque is the state's ``tau_interaction``, what the monitor sees)."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import event, given, settings
from hypothesis import strategies as st
from test_interaction_session import _exercise, _files

from exort.assembly.build import assemble
from exort.assembly.safety_config import load_safety
from safety.state import RunState

MODES = st.sampled_from([
    "passive", "transparent", {"name": "weight_support", "fraction": 80, "damping": 5},
    {"name": "resistive", "stiffness": 10}, {"name": "active_assisted", "tunnel": 3},
])
PATIENTS = st.fixed_dictionaries({
    "strength": st.floats(0.0, 1.0), "max_torque": st.floats(2.0, 15.0),
    "spasticity_gain": st.floats(0.0, 50.0), "catch_velocity": st.floats(0.3, 1.5),
    "tremor_amplitude": st.floats(0.0, 1.0), "seed": st.integers(0, 1000),
})


def _longest_running_streak(above: np.ndarray, running: np.ndarray) -> int:
    """The longest run of consecutive RUNNING cycles with the torque above the bound, on any joint."""
    longest = 0
    for j in range(above.shape[1]):
        streak = 0
        for over, live in zip(above[:, j], running, strict=True):
            streak = streak + 1 if (over and live) else 0
            longest = max(longest, streak)
    return longest


def _run(mode: Any, patient: dict[str, Any], limit: float) -> tuple[np.ndarray, np.ndarray, str, int]:
    """(|tau_int| > limit per cycle and joint, RUNNING per cycle, the outcome, the window in cycles)."""
    with tempfile.TemporaryDirectory() as tmp:
        session, profile = _files(Path(tmp), [_exercise(mode)], patient, limit)
        run = assemble(session=str(session), patient=str(profile), fast=True)
    tau, state = [], []

    def sample(loop: Any) -> None:
        tau.append(loop.state.tau_interaction.copy())
        state.append(loop.supervisor.state is RunState.RUNNING)

    try:
        outcome = run.loop.run(max_cycles=60_000, on_cycle=sample, every=1)
    finally:
        run.loop.joints.shutdown()
        run.loop.ring.close()
    window = math.ceil(load_safety().interaction.window * run.rate_hz - 1e-9)
    return np.abs(np.array(tau)) > limit, np.array(state), outcome, window


@settings(max_examples=8, deadline=None)
@given(mode=MODES, patient=PATIENTS, limit=st.floats(2.0, 10.0))
def test_no_interaction_torque_over_the_bound_for_longer_than_the_window(
        mode: Any, patient: dict[str, Any], limit: float) -> None:
    above, running, outcome, window = _run(mode, patient, limit)
    event(f"outcome: {outcome.split(';')[0]}")
    # the cycle in which the window fills is already PAUSED (or FAULT): RUNNING sees at most window - 1
    assert _longest_running_streak(above, running) < window


def test_a_strong_patient_over_a_low_bound_is_paused_when_the_window_fills() -> None:
    above, running, outcome, window = _run("transparent", {"strength": 1.0, "max_torque": 10.0}, 2.0)
    assert outcome == "paused: interaction_torque"
    assert _longest_running_streak(above, running) == window - 1
