"""Transparency: the torque a simulated patient feels moving one joint in ``transparent`` mode.

For each joint, a session of 6 repetitions moves the patient's goal ±23° around the middle of the
joint's range, other joints still; the simulated patient (strength 1, healthy stiffness and damping, no
tremor, 0.2 s reaction, 1.5 s minimum-jerk movements: a peak speed of about 1 rad/s) follows the goals.
The robot runs ``exort run --fast``'s loop (ADTSMC inside the transparent admittance, safety supervisor,
momentum observer at 20 Hz). The baseline, in the same run, is plain gravity compensation (τ = ĝ(q)) with
the same patient. Printed per joint: the patient's peak speed and the RMS of the torque the patient
exerts on the moving joint (the plant's ground truth) over the repetitions, for both controllers. The
issue's target: RMS ≤ 0.3 N·m at the forearm, ≤ 1 N·m at the shoulder, at up to 1 rad/s.

Run: ``.venv/bin/python bench/bench_transparency.py [--damping D]`` (D: the transparent mode's virtual
damping [N·m·s/rad], default the mode's default).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _interaction import JOINTS, Trace, run_session

#: the middle of each joint's range in the shipped default patient [deg], and the move either side
CENTER = {"shoulder_flexion": 50, "shoulder_abduction": 45, "shoulder_rotation": 0, "elbow_flexion": 70,
          "forearm_pronation": 0}
AMPLITUDE = 23.0
PATIENT = {"strength": 1.0, "reaction_delay": 0.2, "movement_time": 1.5, "seed": 7}


def exercises(joint: str, mode: object) -> list[dict[str, object]]:
    c = CENTER[joint]
    return [{"name": f"move {joint}", "kind": "point_to_point", "repetitions": 6, "rest": 0.5,
             "start": {joint: c - AMPLITUDE},
             "targets": [{"posture": {joint: c + AMPLITUDE}, "hold": 0.5, "duration": 2.0}], "mode": mode}]


def felt(trace: Trace, j: int) -> tuple[float, float]:
    """(peak |q̇| [rad/s], RMS patient torque [N·m]) on joint j over the repetitions."""
    m = trace.repetition >= 0
    return float(np.abs(trace.dq[m, j]).max()), float(np.sqrt(np.mean(trace.true_tau[m, j] ** 2)))


def main() -> None:
    mode: object = "transparent"
    if "--damping" in sys.argv:
        mode = {"name": "transparent", "damping": float(sys.argv[sys.argv.index("--damping") + 1])}
    print(f"transparent mode: {mode}")
    print(f"{'joint':20s} {'mode':22s} {'outcome':12s} {'peak |dq| rad/s':>16s} {'RMS felt N·m':>13s}")
    for j, joint in enumerate(JOINTS):
        for label, trace in (
            ("transparent (ADTSMC)", run_session(exercises(joint, mode), PATIENT)),
            ("gravity compensation", run_session(exercises(joint, "passive"), PATIENT, gravity_only=True)),
        ):
            v, rms = felt(trace, j)
            print(f"{joint:20s} {label:22s} {trace.outcome:12s} {v:16.3f} {rms:13.3f}")


if __name__ == "__main__":
    main()
