"""How close PD + g's initial transient is to a time-optimal one: why ISE ≤ PD's is out of reach on S1 and S2.

The paper scenarios start off their reference (S2 by up to 4.85 rad), so their ISE is set by the first half
second. For each joint this script computes the ISE of the fastest possible move onto the reference that
respects the joint's own actuator: the time-optimal, jerk-limited move (``approach.offset_move``, Ruckig, each
joint on its own, as the dynamic law's shaped approach plans) of the offset δ = q − q_d from (e₀, ė₀, 0) to
rest at 0, with |δ̈| ≤ τ_peak/M_jj(q₀) and |δ⃛| ≤ Ṙ/M_jj(q₀), i.e. 100 % of
the joint's peak torque and torque-rate limit spent on its own inertia at the start pose, nothing left for
gravity, q_d's own motion or the coupling, and no velocity limit. It is an estimate, not a proof of a floor
(the inertia changes along the move, and the coupling can help a joint, as it helps PD + g's shoulder
rotation on S2). Beside it: the shipped ``pd_gravity`` and ``adtsmc_exp`` (or the rows given), with ISE,
ISE over the first second and SATURATED (the share of cycles on a torque or torque-rate limit).

``--shares`` also prints the same move's ISE at shares of each drive (the torque and its rate alike): a
plan that leaves a share 1/1.2 keeps room for S2's +20 % arm on the nominal model's plan.

Run: ``.venv/bin/python bench/transient_bound.py [--scenarios paper_s1,paper_s2] [--controllers ...]
[--shares 1,0.833,0.4]``. Prints one table per scenario; about two simulations per scenario and row.
"""

from __future__ import annotations

import argparse

import numpy as np

from exort.controllers.approach import offset_move
from exort.model import RobotModel, load_robot
from exort.research.robust import run_indices
from exort.research.scenario import Scenario, load_scenario
from exort.research.simulate import simulate

STEP_S = 1e-3


def offset_ise(sc: Scenario, robot: RobotModel, share: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Per joint: the ISE [rad²·s] of the time-optimal offset move (module docstring) at ``share`` of each
    joint's drive, and its duration [s]."""
    ref = sc.reference.start(sc.q0, sc.dq0)
    inertia = np.diag(robot.mass_matrix(np.asarray(sc.q0, dtype=float)))
    move = offset_move(np.asarray(sc.q0) - ref.q, np.asarray(sc.dq0) - ref.dq,
                       share * robot.torque_peak / inertia, share * robot.torque_rate_limit / inertia)
    times = np.arange(0.0, move.duration.max() + STEP_S, STEP_S)
    offset = move.sample(times)[:, 0]
    return (offset**2).sum(axis=0) * STEP_S, move.duration


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="paper_s1,paper_s2")
    ap.add_argument("--controllers", default="pd_gravity,adtsmc_exp")
    ap.add_argument("--shares", default="", help="comma-separated shares of each drive, e.g. 1,0.833,0.4")
    args = ap.parse_args()
    robot = load_robot()
    for name in args.scenarios.split(","):
        sc = load_scenario(name)
        bound, duration = offset_ise(sc, robot)
        print(f"\n{name}: time-optimal offset move, 100 % of each joint's own torque and rate")
        print(f"  per joint ISE {np.array2string(bound, precision=4)}  duration [s] "
              f"{np.array2string(duration, precision=3)}")
        print(f"  | row | ISE | ISE, t < 1 s | SATURATED % | ISE / bound |\n  |---|---|---|---|---|\n"
              f"  | time-optimal offset | {bound.sum():.4g} | {bound.sum():.4g} | (100 % by design) | 1 |")
        for share in (float(x) for x in args.shares.split(",") if x):
            print(f"  at {share:.3g} of each drive: ISE {offset_ise(sc, robot, share)[0].sum():.4g}")
        for ctl in args.controllers.split(","):
            r = simulate(sc, ctl, robot)
            ix = run_indices(sc, r, robot)
            first = r.t < 1.0
            early = float(((r.q[first] - r.q_d[first]) ** 2).sum() * STEP_S)
            print(f"  | {ctl} | {ix['ISE']:.4g} | {early:.4g} | {100 * ix['SATURATED']:.2f} | "
                  f"{ix['ISE'] / bound.sum():.2f} |")


if __name__ == "__main__":
    main()
