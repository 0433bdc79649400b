"""03: load a therapy session and a patient profile, and play its Ruckig-smoothed reference.

Plays the first 20 s of the elbow/forearm session at 1 kHz from the patient's rest posture (as
``exort run`` does before the controller sees it) and checks the reference against the patient's
limits: velocity [rad/s], acceleration [rad/s²] and jerk [rad/s³] per joint.
Run: ``.venv/bin/python examples/03_session_reference.py``
"""

import numpy as np

from exort.model import load_robot
from exort.paths import resolve
from exort.trajectory.patient import load_patient
from exort.trajectory.session import SessionReference, load_session

robot = load_robot()
patient = load_patient(resolve("default", "patients"), robot)
session = load_session(resolve("elbow_forearm", "sessions"), patient, rate_hz=1000.0)
print(f"{session.name}: {len(session.exercises)} exercises, {session.repetitions} repetitions, "
      f"{session.duration:.1f} s planned")

reference = SessionReference(session)
ref = reference.start(patient.rest, np.zeros(len(patient.rest)))
rows = []
for _ in range(20000):  # 20 s at 1 kHz
    ref = reference.next(1e-3)
    rows.append((ref.dq, ref.ddq, ref.dddq))
dq, ddq, dddq = (np.abs(np.array(r)).max(axis=0) for r in zip(*rows, strict=True))
limits = patient.limits
print(f"{'joint':<20}{'|v| max':>9}{'limit':>8}{'|a| max':>9}{'limit':>8}{'|j| max':>9}{'limit':>8}")
for j, name in enumerate(robot.joint_names):
    print(f"{name:<20}{dq[j]:9.3f}{limits.velocity[j]:8.3f}{ddq[j]:9.3f}{limits.acceleration[j]:8.3f}"
          f"{dddq[j]:9.2f}{limits.jerk[j]:8.2f}")
tol = 1e-6  # Ruckig's own numerical tolerance
assert (dq <= limits.velocity + tol).all() and (ddq <= limits.acceleration + tol).all()
assert (dddq <= limits.jerk + tol).all()
print(f"after 20 s: exercise {reference.exercise}, {reference.repetitions_done} repetitions done")
