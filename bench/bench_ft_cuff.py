"""Accuracy and cost of the F/T cuff sensor path (``drivers.ft_cuff``) beside the momentum observer.

The scenario of ``bench_observer.py`` (a simulated patient reaching between two poses for 20 s, lockstep,
1 kHz control): the simulator's F/T sensor at the wrist cuff reads the patient's cuff wrench with noise
(σ 0.2 N per force axis, 0.01 N·m per moment axis) and a bias (tared at enable), low-passed at 20, 50 and
100 Hz; the observer (20 Hz) on the nominal model runs in the same run. Both on the nominal plant and with
every link mass ±20 % (which leaves the kinematics J_S depends on unchanged). Printed: the RMS error as a
share of the true torque's RMS (joints pooled), and the median cost of one ``CuffSensor.update`` and one
``MomentumObserver.update`` beside ``pinocchio.aba``.

Run: ``.venv/bin/python bench/bench_ft_cuff.py``
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import median_us, pinocchio_baseline, row
from bench_observer import PERIOD, POSES, error_share, observer_cost

from drivers.ft_cuff import CuffMount, CuffSensor
from drivers.sim_backend.ft_sensor import SimFtCuff, SimSensorSpec
from exort.model import load_robot

BIAS = np.array([4.0, -3.0, 8.0, 0.3, -0.2, 0.1])  # N, N·m


def main() -> None:
    robot = load_robot()
    aba, _ = pinocchio_baseline(robot.model)
    sensor = CuffSensor(robot.model, CuffMount(), period_s=PERIOD, cutoff_hz=50.0)
    wrench = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    cost = median_us(lambda: sensor.update(wrench, POSES[1]))
    print(row("CuffSensor.update", cost, "µs", f"{cost / aba:.1f} × aba"))
    observer_cost(robot, aba)
    print("error, RMS share of the true interaction torque (t ≥ 1 s)")
    for label, plant_robot in (("nominal plant", robot), ("masses +20 %", robot.perturbed(mass_scale=1.2)),
                               ("masses −20 %", robot.perturbed(mass_scale=0.8))):
        print(row(f"{label}, observer 20 Hz", 100.0 * error_share(robot, plant_robot, 20.0), "%"))
        for cutoff in (20.0, 50.0, 100.0):
            spec = SimSensorSpec(cutoff_hz=cutoff, noise_force=0.2, noise_moment=0.01, bias=BIAS, seed=1)
            share = error_share(robot, plant_robot, 20.0, ft_cuff=SimFtCuff(plant_robot.model, spec, PERIOD))
            print(row(f"{label}, F/T cuff {cutoff:g} Hz", 100.0 * share, "%"))


if __name__ == "__main__":
    main()
