"""07: assist-as-needed: a patient without any effort still completes every repetition.

Runs ``configs/sessions/mode_active_assisted.yaml`` (elbow 20° → 100°, 3 repetitions, a 3° tunnel) with
``configs/patients/sim_weak.yaml`` (strength 0) on the simulator, lockstep. Only the error outside the
tunnel draws help, through a spring whose gain adapts across repetitions (forgetting factor and learning
rate: Emken & Reinkensmeyer). Printed per repetition: the elbow's peak angle [°] and the gain at its start
[N·m/rad]. Run: ``.venv/bin/python examples/07_mode_active_assisted.py``
"""

import numpy as np

from exort.assembly.build import assemble

TARGET, TUNNEL = 100.0, 3.0
run = assemble(session="mode_active_assisted", patient="sim_weak", fast=True)
peak = {}


def sample(loop):
    rep = loop.reference.progress[1]
    if rep >= 0:
        peak[rep] = max(peak.get(rep, -np.inf), np.degrees(loop.state.q[3]))


outcome = run.run_bare(sample)
gains = run.loop.reference.modes[0].gains
print(f"outcome: {outcome}")
for rep, p in sorted(peak.items()):
    print(f"repetition {rep}: peak {p:.1f}° (target {TARGET:g}°), gain {gains[rep][3]:.1f} N·m/rad")
assert outcome == "completed"
assert all(p >= TARGET - TUNNEL for p in peak.values())
