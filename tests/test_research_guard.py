"""The research runs' supervisor (``exort.research.guard.ResearchGuard``): its compiled running ``limit`` gives
what the pass-through supervisor gives, command for command, on every kind of cycle."""

from __future__ import annotations

import numpy as np
import pytest

from exort.research.guard import ResearchGuard
from hal.types import JointState
from safety.pass_through import PassThroughSupervisor

PEAK = np.array([40.0, 40.0, 20.0, 20.0, 5.0])
BOUND = 0.5


def _state(q: list[float], dq: list[float]) -> JointState:
    s = JointState.zeros(5)
    s.q[:], s.dq[:] = q, dq
    return s


CASES = {
    "within": ([0.1, -0.2, 0.3, 0.0, 1.0], [0.5] * 5, [1.0, -50.0, 25.0, -0.0, 4.9]),
    "clipped": ([0.0] * 5, [0.0] * 5, [41.0, -41.0, 20.0, -20.0, 1e300]),
    "error at the bound": ([0.5, -0.5, 0.0, 0.0, 0.0], [0.0] * 5, [1.0] * 5),
    "error over the bound": ([0.0, 0.0, 0.0, 0.0, 0.5000001], [0.0] * 5, [1.0] * 5),
    "nan q": ([np.nan, 0.0, 0.0, 0.0, 0.0], [0.0] * 5, [1.0] * 5),
    "inf dq": ([0.0] * 5, [0.0, 0.0, np.inf, 0.0, 0.0], [1.0] * 5),
    "nan torque": ([0.0] * 5, [0.0] * 5, [1.0, np.nan, 0.0, 0.0, 0.0]),
    "inf torque": ([0.0] * 5, [0.0] * 5, [1.0, 0.0, 0.0, -np.inf, 0.0]),
}


@pytest.mark.parametrize("case", CASES)
def test_the_guard_commands_what_the_pass_through_commands(case: str) -> None:
    """Same command bits, same pose, same verdict, same divergence message, for each case, a strided torque (a
    column of a table) and a missing torque."""
    q, dq, tau = CASES[case]
    q_ref = np.zeros(5)
    for torque in (np.array(tau), np.repeat(tau, 2)[::2], None):
        sups = ResearchGuard(PEAK, BOUND), PassThroughSupervisor(PEAK, divergence_rad=BOUND)
        out = []
        for sup in sups:
            sup.check(0, _state(q, dq))
            cmd = sup.limit(torque, q_ref)
            out.append((cmd.values.tobytes(), cmd.brake, sup.stop_pose.tobytes(), sup.diverged, sup.ended,
                        sup.state, sup.check(1, _state(q, dq)).action))
        assert out[0] == out[1]
