"""Late cycles in the supervised loop (``exort run``'s assembly, lockstep with ``SimJointInterface.stall``):
the plant runs on with the command held while the loop is stalled, then the loop skips ahead, as under
the real-time scheduler on a loaded machine. The default ADTSMC must ride through a stall without a
fault: its integrator advances one control period, not the gap, and it tracks the torque the limiter
wrote (``SlidingMode.track``)."""

from __future__ import annotations

import numpy as np
import pytest

from exort.assembly.build import assemble
from safety.state import RunState

STALL_AT = 500  # cycles: the arm is moving towards the first posture
AFTER = 2600  # cycles observed after the stall


@pytest.mark.parametrize("controller", [None, "configs/controllers/paper/adtsmc_exp.yaml"])
@pytest.mark.parametrize("stall_periods", [124, 250])  # 124 ms: the stall seen in a real-time run
def test_adtsmc_rides_through_a_stall(stall_periods: int, controller: str | None) -> None:
    """The default (bounded) law, and the printed law of the paper protocol."""
    run = assemble(fast=True) if controller is None else assemble(controller=controller, fast=True)
    loop, sup = run.loop, run.supervisor
    joints, ctl = loop.joints, loop.controller
    loop.run(max_cycles=STALL_AT)
    assert sup.state is RunState.RUNNING
    joints.stall(stall_periods - 1)
    loop.step(stall_periods)  # the late cycle: stall_periods periods after the previous one
    requests, written, surface = [], [], []
    for _ in range(AFTER):
        loop.step()
        requests.append(ctl.u.copy())
        written.append(joints._tau.copy())
        surface.append(ctl.diagnostics()["s"])
    faults = [r.message(sup.limits.names) for r in sup.log.records if r.kind == "fault"]
    assert sup.state is RunState.RUNNING and not faults, faults
    rate_step = sup.limits.torque_rate_max * loop.period_s
    # after the late cycle the law's own step stays within one period's torque-rate limit ...
    assert (np.abs(np.diff(np.array(requests), axis=0)) <= rate_step * (1 + 1e-9)).all()
    # ... and it is what the limiter wrote (tracking), so the law never drifts from the arm's torque
    np.testing.assert_array_equal(np.array(requests), np.array(written))
    # The stall leaves the arm off its surface s = ė + α₁e. Once σ is back near 0, s obeys
    # ṡ ≈ −α₂|s|^γ sign(s) and falls back to the band in which the boundary layer of the bounded reaching
    # law holds σ (|s| ≲ |σ|/α₂, docs/controllers.md): it never exceeds its value just after the stall,
    # and (α₂ = 10 /s) it ends well inside it.
    s = np.abs(np.array(surface))
    big = s[100] > 0.02
    assert big.any()  # the stall did push the arm off its surface
    checkpoints = s[100::100][:, big]
    assert (checkpoints <= checkpoints[0] * (1 + 1e-3)).all(), checkpoints
    if controller is None:
        assert (s[-1, big] < 0.2 * s[100, big]).all(), (s[-1, big], s[100, big])
        return
    # the printed sign law holds σ at 0: s follows ṡ = −α₂|s|^γ sign(s) itself, and |s| never grows;
    # (nominal plant) s(t)^(1−γ) = s₀^(1−γ) + (γ−1)α₂ t
    assert (np.diff(checkpoints, axis=0) <= 1e-3).all(), checkpoints
    g, a2 = ctl.gamma, ctl.alpha2
    t = (AFTER - 1 - 100) * loop.period_s
    predicted = (s[100] ** (1 - g) + (g - 1) * a2 * t) ** (1 / (1 - g))
    j = int(np.argmax(s[100]))
    assert abs(s[-1, j] - predicted[j]) < 0.15 * predicted[j], (s[-1, j], predicted[j])
