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


@pytest.mark.parametrize("stall_periods", [124, 250])  # 124 ms: the stall seen in a real-time run
def test_adtsmc_rides_through_a_stall(stall_periods: int) -> None:
    run = assemble(fast=True)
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
    # The stall leaves the arm off its surface s = ė + α₁e. Once σ is back at 0 (within ~0.1 s), s obeys
    # ṡ = −α₂|s|^γ sign(s): |s| never grows, and (nominal plant) s(t)^(1−γ) = s₀^(1−γ) + (γ−1)α₂ t.
    s = np.abs(np.array(surface))
    big = s[100] > 0.02
    assert big.any()  # the stall did push the arm off its surface
    checkpoints = s[100::100][:, big]
    assert (np.diff(checkpoints, axis=0) <= 1e-3).all(), checkpoints
    g, a2 = ctl.gamma, ctl.alpha2
    t = (AFTER - 1 - 100) * loop.period_s
    predicted = (s[100] ** (1 - g) + (g - 1) * a2 * t) ** (1 / (1 - g))
    j = int(np.argmax(s[100]))
    assert abs(s[-1, j] - predicted[j]) < 0.15 * predicted[j], (s[-1, j], predicted[j])
