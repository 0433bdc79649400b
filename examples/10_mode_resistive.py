"""10: the resistive mode: an elastic and viscous resistance against the patient's motion.

Runs ``configs/sessions/mode_resistive.yaml`` (stiffness 5 N·m/rad) and the same session at 20 N·m/rad
with ``configs/patients/sim_healthy.yaml`` (strength 1, at most 10 N·m) on the simulator, lockstep. The
patient pushes toward each goal; the resistance grows with the distance from the exercise's start, so a
stiffer setting leaves a smaller active range. Printed: the elbow's active range of motion [°] for each
stiffness. Run: ``.venv/bin/python examples/10_mode_resistive.py``
"""

import tempfile
from pathlib import Path

import numpy as np
import yaml

from exort.assembly.build import assemble
from exort.paths import CONFIG_DIR


def active_range(stiffness, folder):
    spec = yaml.safe_load((CONFIG_DIR / "sessions" / "mode_resistive.yaml").read_text())
    spec["exercises"][0]["mode"]["stiffness"] = stiffness
    path = Path(folder) / f"resistive_{stiffness}.yaml"
    path.write_text(yaml.safe_dump(spec))
    run = assemble(session=str(path), patient="sim_healthy", fast=True)
    q = []

    def sample(loop):
        if loop.reference.progress[1] >= 0:
            q.append(loop.state.q[3])

    outcome = run.run_bare(sample)
    assert outcome == "completed", outcome
    return float(np.degrees(max(q) - min(q)))


with tempfile.TemporaryDirectory() as tmp:
    ranges = {k: active_range(k, tmp) for k in (5, 20)}
for k, r in ranges.items():
    print(f"stiffness {k:2d} N·m/rad: active range {r:.1f}°")
assert ranges[20] < ranges[5]
