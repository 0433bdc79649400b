"""Cycle cost of the interaction modes and the interaction-torque observer.

One elbow exercise (5 repetitions) with a simulated patient at strength 0.6, through ``exort run --fast``'s
loop (lockstep, 1 kHz): first without the observer in passive mode (the loop before issue 19), then with
the observer in every mode, in the same process, one after another. Printed per run: the median of each
phase's time over the repetitions' cycles [µs] and of the loop's own compute (every phase but ``write``,
which under lockstep is the simulated plant's integration, not loop work), with the change against the
baseline (the loop before issue 19) and against passive with the observer (what a mode itself adds). The
issue's target: the modes add ≤ 20 % to the cycle cost.

Run: ``.venv/bin/python bench/bench_modes_cost.py``
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _interaction import Trace, run_session

from exort.telemetry.ring import PHASES
from hal.types import FloatArray

MODES: tuple[object, ...] = ("passive", "transparent", {"name": "weight_support", "fraction": 50}, "resistive",
                             {"name": "active_assisted", "tunnel": 3})
PATIENT = {"strength": 0.6, "seed": 3}


def exercise(mode: object) -> list[dict[str, object]]:
    return [{"name": "elbow", "kind": "point_to_point", "repetitions": 5, "rest": 1.0,
             "start": {"elbow_flexion": 20},
             "targets": [{"posture": {"elbow_flexion": 100}, "hold": 1.0, "duration": 2.5}], "mode": mode}]


def medians(trace: Trace) -> tuple[FloatArray, float]:
    m = trace.repetition >= 0
    ph = trace.phase_ns[m] / 1e3
    own = np.delete(ph, PHASES.index("write"), axis=1).sum(axis=1)
    return np.median(ph, axis=0), float(np.median(own))


def main() -> None:
    runs = [("passive, no observer", run_session(exercise("passive"), PATIENT, observer=False))]
    runs += [(f"{m if isinstance(m, str) else m['name']}", run_session(exercise(m), PATIENT)) for m in MODES]
    base, passive = medians(runs[0][1])[1], medians(runs[1][1])[1]
    print(f"{'run':22s} " + " ".join(f"{p:>9s}" for p in PHASES) + f" {'loop µs':>9s} {'vs base':>8s} "
          f"{'vs passive':>10s}")
    for label, trace in runs:
        phases, own = medians(trace)
        print(f"{label:22s} " + " ".join(f"{x:9.1f}" for x in phases) + f" {own:9.1f} {100 * (own / base - 1):+7.1f}%"
              f" {100 * (own / passive - 1):+9.1f}%")


if __name__ == "__main__":
    main()
