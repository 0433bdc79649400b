"""Late cycles in the supervised loop (``exort run``'s assembly, lockstep with ``SimJointInterface.stall``):
the plant runs on with the command held while the loop is stalled, then the loop skips ahead, as under
the real-time scheduler on a loaded machine. The default ADTSMC must ride through a gap below the stall
limit without a fault: the loop gives it and the reference one control period, not the gap, and it tracks
the torque the limiter wrote (``SlidingMode.track``). A gap of the stall limit or more is a ``stall``."""

from __future__ import annotations

import numpy as np
import pytest

from exort.assembly.build import Assembled, assemble
from exort.assembly.safety_config import load_safety
from exort.trajectory.reference import Reference
from hal.types import FloatArray, JointState
from safety.monitors import MonitorSettings
from safety.reactions import Cause
from safety.state import RunState

STALL_AT = 500  # cycles: the arm is moving towards the first posture
AFTER = 2600  # cycles observed after the stall
LIMIT = MonitorSettings().stall_periods


def _late_cycle(gap: int, controller: str | None = None) -> tuple[Assembled, list[float]]:
    """The assembled run (the default controller, or ``controller``), RUNNING, after one cycle ``gap`` periods
    late; the dt the controller and the reference were given in every cycle since the start."""
    run = assemble(fast=True) if controller is None else assemble(controller=controller, fast=True)
    loop = run.loop
    dts: list[float] = []
    update, advance = loop.controller.update, loop.reference.next

    def spy_update(t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        dts.append(dt)
        return update(t, state, ref, dt)

    def spy_next(dt: float) -> Reference:
        dts.append(dt)
        return advance(dt)

    loop.controller.update = spy_update  # type: ignore[method-assign]
    loop.reference.next = spy_next  # type: ignore[method-assign]
    loop.run(max_cycles=STALL_AT)
    assert run.supervisor.state is RunState.RUNNING
    loop.joints.stall(gap - 1)
    loop.step(gap)  # the late cycle: gap periods after the previous one
    return run, dts


def test_a_late_cycle_gives_the_controller_and_the_reference_one_period() -> None:
    run, dts = _late_cycle(LIMIT - 1)
    assert dts and set(dts) == {run.loop.period_s}  # no leap of the reference over the gap, no long integration
    assert run.loop.t == pytest.approx((STALL_AT - 1 + LIMIT - 1) * run.loop.period_s)  # the loop's time has it


def test_a_half_second_stall_is_a_stall_not_a_runaway() -> None:
    """0.5 s away: the stall fault in that very cycle, with the safety config's reaction, before the controller
    runs; the arm then comes to rest under the stop law and nothing blames a runaway controller."""
    gap = 500
    run, dts = _late_cycle(gap)
    loop, sup = run.loop, run.supervisor
    controller_cycles = len(dts)
    for _ in range(1000):
        loop.step()
    faults = [r for r in sup.log.records if r.kind == "fault"]
    assert [r.cause for r in faults] == ["stall"], [r.message(sup.limits.names) for r in faults]
    rec = faults[0]
    assert rec.cycle == STALL_AT and rec.reaction == load_safety().supervisor.reactions[Cause.STALL].value
    assert rec.message(sup.limits.names).startswith(f"the control loop stalled for {gap * loop.period_s:.4g} s")
    assert len(dts) == controller_cycles  # neither the controller nor the reference ran after the stall
    assert sup.state is RunState.FAULT and sup.settled and np.abs(loop.state.dq).max() < 1e-3


@pytest.mark.parametrize("controller", [None, "configs/controllers/paper/adtsmc_exp.yaml"])
def test_adtsmc_rides_through_the_longest_gap_below_the_stall_limit(controller: str | None) -> None:
    """The default (bounded) law, and the printed law of the paper protocol."""
    run, _ = _late_cycle(LIMIT - 1, controller)
    loop, sup = run.loop, run.supervisor
    joints, ctl = loop.joints, loop.controller
    requests, written, surface, sigma = [], [], [], []
    for _ in range(AFTER):
        loop.step()
        requests.append(ctl.u.copy())
        written.append(joints._tau.copy())
        surface.append(ctl.diagnostics()["s"].copy())  # rewritten two updates later
        sigma.append(ctl.diagnostics()["sigma"].copy())
    faults = [r.message(sup.limits.names) for r in sup.log.records if r.kind == "fault"]
    assert sup.state is RunState.RUNNING and not faults, faults
    rate_step = sup.limits.torque_rate_max * loop.period_s
    # after the late cycle the law's own step stays within one period's torque-rate limit ...
    assert (np.abs(np.diff(np.array(requests), axis=0)) <= rate_step * (1 + 1e-9)).all()
    # ... and it is what the limiter wrote (tracking), so the law never drifts from the arm's torque
    np.testing.assert_array_equal(np.array(requests), np.array(written))
    # The stall leaves the arm off its surface s = ė + α₁e. Once σ is back near 0, s obeys
    # ṡ ≈ −α₂|s|^γ sign(s) and falls back to the band in which the boundary layer of the bounded reaching
    # law holds σ (|s| ≲ (|σ|/α₂)^(1/γ), where ṡ ≈ 0 in σ = ṡ + α₂|s|^γ sign(s), docs/controllers.md): it
    # never exceeds its value just after the stall,
    # and (α₂ = 10 /s) it ends well inside it.
    s = np.abs(np.array(surface))
    big = s[100] > 0.02
    assert big.any()  # the stall did push the arm off its surface
    checkpoints = s[100::100][:, big]
    assert (checkpoints <= checkpoints[0] * (1 + 1e-3)).all(), checkpoints
    # (nominal plant, σ ≡ 0) s(t)^(1−γ) = s₀^(1−γ) + (γ−1)α₂ t, and s₀ e^(−α₂t) at γ = 1
    g, a2 = ctl.gamma, ctl.alpha2
    t = (AFTER - 1 - 100) * loop.period_s
    predicted = (s[100] * np.exp(-a2 * t) if g == 1.0
                 else (s[100] ** (1 - g) + (g - 1) * a2 * t) ** (1 / (1 - g)))
    if controller is None:
        assert (s[-1, big] < 0.2 * s[100, big]).all(), (s[-1, big], s[100, big])
        # the bounded law's σ is not 0 but within its boundary layer: s ends on the closed form's decay or
        # inside the band |s| ≲ (|σ|/α₂)^(1/γ) that σ keeps it in, whichever is larger
        band = (np.abs(np.array(sigma))[-500:].max(axis=0) / a2) ** (1.0 / g)
        assert (s[-1, big] <= np.maximum(predicted, band)[big]).all(), (s[-1, big], predicted[big], band[big])
        return
    # the printed sign law holds σ at 0: s follows ṡ = −α₂|s|^γ sign(s) itself, and |s| never grows
    assert (np.diff(checkpoints, axis=0) <= 1e-3).all(), checkpoints
    j = int(np.argmax(s[100]))
    assert abs(s[-1, j] - predicted[j]) < 0.15 * predicted[j], (s[-1, j], predicted[j])
