"""06: the passive mode: the robot plays the session's path whatever the patient does.

Runs ``configs/sessions/mode_passive.yaml`` (elbow 20° → 100°, 3 repetitions) on the simulator with the
simulated patient of ``configs/patients/sim_moderate.yaml`` (strength 0.6), lockstep, as ``exort run
--fast`` does. Passive leaves the reference unshaped (no mode torque), so the arm tracks the session's
path: printed are the RMS tracking error [°] and the patient's peak torque on the elbow [N·m] (the loop's
interaction-torque estimate). Run: ``.venv/bin/python examples/06_mode_passive.py``
"""

import numpy as np

from exort.assembly.build import assemble

run = assemble(session="mode_passive", patient="sim_moderate", fast=True)
errors, tau_int, mode_tau = [], [], []


def sample(loop):
    if loop.reference.progress[1] >= 0:
        errors.append(loop.state.q[3] - loop.ref.q[3])
        tau_int.append(loop.state.tau_interaction[3])
        mode_tau.append(loop.reference.mode_torque[3])


outcome = run.run_bare(sample)
print(f"outcome: {outcome}")
print(f"elbow RMS tracking error {np.degrees(np.sqrt(np.mean(np.square(errors)))):.3f}°, "
      f"patient's peak torque {np.abs(tau_int).max():.2f} N·m")
assert outcome == "completed"
assert np.isnan(mode_tau).all()  # passive: the session's reference, no mode torque
