"""08: the transparent mode: the patient moves the arm; the robot carries its own dynamics.

Runs ``configs/sessions/mode_transparent.yaml`` with ``configs/patients/sim_healthy.yaml`` (strength 1)
on the simulator, lockstep. The reference is a virtual arm (small inertia and damping) driven by the
interaction torque, which the ADTSMC tracks; the session's path is not imposed, but its goals cue the
patient. Printed: the elbow's peak angle per repetition [°] (reached by the patient alone) and the RMS
torque the patient exerts on the elbow [N·m] (the plant's ground truth). bench/bench_transparency.py
measures it per joint against gravity compensation. Run: ``.venv/bin/python examples/08_mode_transparent.py``
"""

import numpy as np

from exort.assembly.build import assemble

GOAL = 100.0
run = assemble(session="mode_transparent", patient="sim_healthy", fast=True)
joints = run.loop.joints
peak, felt = {}, []


def sample(loop):
    rep = loop.reference.progress[1]
    if rep >= 0:
        peak[rep] = max(peak.get(rep, -np.inf), np.degrees(loop.state.q[3]))
        felt.append(joints.patient_torque[3])


outcome = run.run_bare(sample)
print(f"outcome: {outcome}")
for rep, p in sorted(peak.items()):
    print(f"repetition {rep}: peak {p:.1f}° (the patient's goal {GOAL:g}°)")
print(f"RMS torque the patient exerts on the elbow: {np.sqrt(np.mean(np.square(felt))):.3f} N·m")
assert outcome == "completed"
assert all(abs(p - GOAL) < 3.0 for p in peak.values())
