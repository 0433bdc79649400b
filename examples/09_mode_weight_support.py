"""09: weight support: the robot carries a fraction of the arm's weight, the patient the rest.

Runs ``configs/sessions/mode_weight_support.yaml`` (50 %) and the same session at 100 % with
``configs/patients/sim_weak.yaml`` (strength 0: no effort) on the simulator, lockstep. At 100 % the
virtual arm is weightless and the elbow stays where the exercise starts it; at 50 % half its weight
pulls it down until the soft wall at the patient's range of motion holds it. Printed: how far the elbow
sank below its start [°] for each fraction. Run: ``.venv/bin/python examples/09_mode_weight_support.py``
"""

import tempfile
from pathlib import Path

import numpy as np
import yaml

from exort.assembly.build import assemble
from exort.paths import CONFIG_DIR


def sink(fraction, folder):
    spec = yaml.safe_load((CONFIG_DIR / "sessions" / "mode_weight_support.yaml").read_text())
    spec["exercises"][0]["mode"]["fraction"] = fraction
    path = Path(folder) / f"support_{fraction}.yaml"
    path.write_text(yaml.safe_dump(spec))
    run = assemble(session=str(path), patient="sim_weak", fast=True)
    low, start = [np.inf], []

    def sample(loop):
        if loop.reference.progress[1] >= 0:
            start.append(start[0] if start else loop.state.q[3])
            low[0] = min(low[0], loop.state.q[3])

    outcome = run.run_bare(sample)
    assert outcome == "completed", outcome
    return float(np.degrees(start[0] - low[0]))


with tempfile.TemporaryDirectory() as tmp:
    sinks = {f: sink(f, tmp) for f in (100, 50)}
for f, s in sinks.items():
    print(f"weight support {f:3d} %: the elbow sank {s:.2f}° below its start")
assert sinks[100] < 1.0 < sinks[50]
