"""Assist-as-needed: completion without effort, the assistance share over repetitions, and fatigue.

An elbow exercise (20° → 100°, 2.5 s moves, 1 s hold, 1 s rest) in ``active_assisted`` mode with the
mode's default parameters and a 3° tunnel, through ``exort run --fast``'s loop, with three simulated
patients: strength 0 (10 repetitions); strength 0.6 (10 repetitions); strength 0.6 for 10 repetitions,
then fatigue (strength −50 % a repetition from repetition 10 on, floor 30 %) for 10 more. Printed per repetition: the
elbow's peak angle, whether the repetition completed (the peak within the tunnel of the target), the
assistance share (the robot's positive work on the motion, Σ max(τ_mode·q̇, 0), over it plus the
patient's, Σ max(τ_int·q̇, 0), with τ_int the loop's estimate), and the gain at its start.

Targets (issue 19): strength 0 completes every repetition; at strength 0.6 the share falls over 10
repetitions; after the strength drops it rises again within 3 repetitions.

Run: ``.venv/bin/python bench/bench_assist.py [--movement-time T]`` (T: the simulated patient's
minimum-jerk movement time [s]; default the patient model's 1.5 s, which leads the exercise's 2.5 s moves).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _interaction import Trace, run_session

ELBOW = 3
START, TARGET, TUNNEL = 20.0, 100.0, 3.0


def exercise(reps: int) -> list[dict[str, object]]:
    return [{"name": "elbow, assisted", "kind": "point_to_point", "repetitions": reps, "rest": 1.0,
             "start": {"elbow_flexion": START},
             "targets": [{"posture": {"elbow_flexion": TARGET}, "hold": 1.0, "duration": 2.5}],
             "mode": {"name": "active_assisted", "tunnel": TUNNEL}}]


def per_repetition(trace: Trace) -> list[tuple[float, bool, float, float]]:
    """(peak elbow [deg], completed, assistance share, gain at the start [N·m/rad]) per repetition."""
    out = []
    power_robot = np.maximum(np.nan_to_num(trace.mode_tau) * trace.dq, 0.0).sum(axis=1)
    power_patient = np.maximum(trace.est_tau * trace.dq, 0.0).sum(axis=1)
    for r in range(int(trace.repetition.max()) + 1):
        m = trace.repetition == r
        peak = float(np.degrees(trace.q[m, ELBOW].max()))
        robot, patient = power_robot[m].sum(), power_patient[m].sum()
        share = robot / (robot + patient) if robot + patient > 0 else float("nan")
        gain = float(trace.gains[r][ELBOW]) if r < len(trace.gains) else float("nan")
        out.append((peak, peak >= TARGET - TUNNEL, share, gain))
    return out


def show(label: str, trace: Trace) -> list[tuple[float, bool, float, float]]:
    rows = per_repetition(trace)
    print(f"\n{label}: {trace.outcome}")
    print(f"{'rep':>4s} {'peak °':>8s} {'done':>5s} {'assist %':>9s} {'gain N·m/rad':>13s}")
    for r, (peak, done, share, gain) in enumerate(rows):
        print(f"{r:4d} {peak:8.1f} {'yes' if done else 'NO':>5s} {100 * share:9.1f} {gain:13.1f}")
    return rows


def main() -> None:
    timing = {}
    if "--movement-time" in sys.argv:
        timing = {"movement_time": float(sys.argv[sys.argv.index("--movement-time") + 1])}
    print(f"patient timing: {timing or 'the model defaults'}")
    zero = show("strength 0", run_session(exercise(10), {"strength": 0.0, "seed": 1, **timing}))
    print(f"completed {sum(d for _, d, _, _ in zero)}/{len(zero)} repetitions")
    part = show("strength 0.6", run_session(exercise(10), {"strength": 0.6, "seed": 1, **timing}))
    shares = np.array([s for _, _, s, _ in part])
    slope = np.polyfit(np.arange(len(shares)), shares, 1)[0]
    print(f"assistance share: rep 0 {100 * shares[0]:.1f} %, rep 9 {100 * shares[-1]:.1f} %, "
          f"least-squares slope {100 * slope:+.2f} points/rep")
    tired = show("strength 0.6, fatigue from rep 10", run_session(
        exercise(20), {"strength": 0.6, "fatigue_per_repetition": 0.5, "fatigue_onset": 9, "fatigue_floor": 0.3,
                       "seed": 1, **timing}))
    t = np.array([s for _, _, s, _ in tired])
    rises = [r for r in range(10, 13) if t[r] > t[9]]
    print(f"assistance share at rep 9, the last at full strength: {100 * t[9]:.1f} %; reps 10-12 "
          f"{', '.join(f'{100 * x:.1f}' for x in t[10:13])} %; first rep above rep 9's: "
          f"{rises[0] if rises else 'none within 3'}")


if __name__ == "__main__":
    main()
