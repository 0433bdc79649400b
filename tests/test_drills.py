"""Every drill on every joint tests the safety layer, not the plant's numerics: its physical effect is
bounded, the monitor it targets trips within the drill's stated number of cycles with its configured
reaction, and the measured state stays finite throughout. A drill whose monitor does not trip fails, and
says so. Lockstep (``exort run --fast``'s assembly), the injection early in the session.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exort.assembly.build import Assembled, assemble
from exort.assembly.safety_config import DEFAULT_SAFETY
from exort.cli import main
from exort.operator_io.drills import JOINT_KINDS, KINDS, PUSH_FACTOR, TARGETS
from exort.paths import CONFIG_DIR
from hal.types import FloatArray
from safety.reactions import Cause, Reaction

T = 0.6  # injection time [s]: the arm is held or starting to move
JOINTS = ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation", "elbow_flexion", "forearm_pronation")
AFTER = 300  # cycles run after the targeted monitor tripped (the reaction, and the state staying finite)
CASES = [f"{k}@{T}:{j}" for k in JOINT_KINDS for j in JOINTS] + [f"{k}@{T}" for k in KINDS if k not in JOINT_KINDS]


def drill_run(spec: str, safety: str | None = None, patient: str = "default",
              ) -> tuple[Assembled, dict[str, Any], FloatArray, FloatArray, dict[int, FloatArray]]:
    """Run ``spec`` until its monitor tripped and AFTER more cycles (or past its deadline); the drill's report,
    the largest |q|, |q̇| measured, the largest external torque per joint, and τ_int per cycle."""
    run = assemble(fast=True, inject=[spec], safety=safety, patient=patient)
    loop, drill = run.loop, run.drill
    assert drill is not None
    external = drill.external_torque
    peak_ext = np.zeros(loop.n)

    def recorded(t: float) -> FloatArray:
        tau = external(t)
        np.maximum(peak_ext, np.abs(tau), out=peak_ext)
        return tau

    drill.external_torque = recorded  # type: ignore[method-assign]
    loop.joints.plant.joint_torque = recorded  # type: ignore[attr-defined]
    targets = {c.value for c in TARGETS[drill.injections[0].kind]}
    worst_q = worst_dq = 0.0
    tripped_at = None
    tau_int: dict[int, FloatArray] = {}
    end = round(T / loop.period_s) + drill.deadline_cycles(drill.injections[0], run.supervisor) + AFTER
    loop.run(max_cycles=1)  # activates the joints and arms the supervisor; then cycle by cycle
    while not loop.finished and loop.cycle < end and (tripped_at is None or loop.cycle < tripped_at + AFTER):
        loop.step()
        tau_int[loop.cycle - 1] = np.array(loop.state.tau_interaction)  # the state of the cycle just run
        worst_q = max(worst_q, float(np.abs(loop.state.q).max()))  # NaN makes max NaN: caught below
        worst_dq = max(worst_dq, float(np.abs(loop.state.dq).max()))
        assert np.isfinite(loop.state.q).all() and np.isfinite(loop.state.dq).all(), (spec, loop.cycle)
        if tripped_at is None and any(r.cause in targets for r in run.supervisor.log.records):
            tripped_at = loop.cycle
    return run, drill.report(run.supervisor)[0], np.array([worst_q, worst_dq]), peak_ext, tau_int


@pytest.mark.parametrize("spec", CASES)
def test_every_drill_trips_its_monitor_in_time_and_the_state_stays_finite(spec: str) -> None:
    run, d, worst, peak_ext, tau_int = drill_run(spec)
    limits = run.supervisor.limits
    assert d["passed"], d["verdict"]
    assert d["monitor_cause"] in d["monitor"] and d["monitor_cycle"] - d["inject_cycle"] <= d["deadline_cycles"]
    rec = next(r for r in run.supervisor.log.records if r.cause == d["monitor_cause"])
    reaction = run.supervisor.reactions[Cause(rec.cause)]
    settled = ("PAUSED",) if reaction is Reaction.YIELD else ("FAULT", "ESTOP")
    assert rec.reaction == reaction.value and rec.after in settled
    assert not any(r.cause == "nonfinite_state" for r in run.supervisor.log.records)
    # a plausible arm: within a few times the joints' speed limits and a turn of the mechanical range
    assert worst[1] < 4 * limits.velocity_max.max() and worst[0] < np.abs(limits.position_max).max() + 1.0, worst
    j = limits.names.index(d["joint"])
    if d["kind"] == "push":  # a bounded hand on the pushed joint, nothing elsewhere
        assert 0 < peak_ext[j] <= PUSH_FACTOR * limits.torque_peak[j] * (1 + 1e-12)
        assert (np.delete(peak_ext, j) == 0).all()
    elif d["kind"] == "saturate":  # the patient's spasm never exceeds twice the joint's peak torque
        assert peak_ext[j] <= 2 * limits.torque_peak[j] * (1 + 1e-12) and (np.delete(peak_ext, j) == 0).all()
        _first_saturate_monitor(run, d, rec, tau_int)
    else:
        assert (peak_ext == 0).all()


def _first_saturate_monitor(run: Assembled, d: dict[str, Any], rec: Any, tau_int: dict[int, FloatArray]) -> None:
    """The default profile bounds the person's torque: the monitor that trips first on the drilled joint does
    so in the cycle its condition on the estimate τ̂ is met: a catch (|τ̂| at least the catch torque, rising
    faster than the catch rate), the window's cycles in a row above the bound, or else saturation with τ̂
    never above the bound for the window."""
    inter, j, c = run.supervisor.interaction, run.supervisor.limits.names.index(d["joint"]), rec.cycle
    assert inter is not None and rec.joint == j
    above = [abs(tau_int[k][j]) > inter.limit[j] for k in range(d["inject_cycle"], c + 1)]
    if d["monitor_cause"] == "spasticity_catch":
        rise = (abs(tau_int[c][j]) - abs(tau_int[c - 1][j])) / run.loop.period_s
        assert abs(tau_int[c][j]) >= inter.settings.catch_torque and rise > inter.settings.catch_rate
    elif d["monitor_cause"] == "interaction_torque":
        assert above[-inter.window_cycles:] == [True] * inter.window_cycles and not above[-inter.window_cycles - 1]
    else:
        run_length = 0
        for a in above:
            run_length = run_length + 1 if a else 0
            assert run_length < inter.window_cycles
        assert d["monitor_cause"] == "torque_saturation"


def test_a_drill_whose_monitor_cannot_trip_fails_and_says_so(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A saturation time longer than the saturate drill holds the command at the peak: the monitor cannot trip
    in time, so the drill fails (exit 1) and names the monitor and its deadline."""
    safety = tmp_path / "slow_saturation.yaml"
    text = DEFAULT_SAFETY.read_text(encoding="utf-8")
    assert "  saturation_time: 0.2 " in text
    safety.write_text(text.replace("  saturation_time: 0.2 ", "  saturation_time: 1.5 "), encoding="utf-8")
    spec = f"saturate@{T}:elbow_flexion"
    profile = tmp_path / "no_interaction_bound.yaml"  # torque_saturation alone watches the held command
    text = (CONFIG_DIR / "patients" / "default.yaml").read_text(encoding="utf-8")
    profile.write_text("".join(line for line in text.splitlines(keepends=True)
                               if not line.startswith("max_interaction_torque:")), encoding="utf-8")
    _, d, _, _, _ = drill_run(spec, str(safety), str(profile))
    assert not d["passed"]
    monitors = "interaction_torque or spasticity_catch or torque_saturation"
    expected = f"{spec}: {monitors} never tripped, not within {d['deadline_cycles']} cycles"
    assert d["verdict"].startswith(expected), d["verdict"]
    code = main(["run", "--fast", "--quiet", "--rerun", "off", "--session", "shoulder_flexion", "--safety", str(safety),
                 "--patient", str(profile), "--out", str(tmp_path / "rec"), "--inject", spec])
    assert code == 1
    assert f"FAILED: {d['verdict']}" in capsys.readouterr().out
