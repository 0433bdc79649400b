"""Cost of one control cycle on the simulator, per phase, and lockstep speed of a whole session.

1. Per-phase compute of ``ControlLoop.step`` (read, safety, reference, control, write, telemetry) in
   lockstep over a real session, median and p99 [µs]. Under lockstep the plant integration (5 sub-steps
   of Pinocchio ABA per 1 ms cycle, the simulated patient's torque held) runs inside ``write``; it is the
   simulator's cost, not the runtime's. A third run of the same session times every ``plant.step`` and
   every ``controller.update`` call as the session makes them (the arm moving, the patient pushing); the
   patient's own torque model, also inside ``write``, is timed there too but left in the cycle; the ratio
   with a plant held still at one pose (no motion, no patient) is printed beside. Target:
   the whole cycle with ``adtsmc_exp`` at most 150 µs median, and at most 2 × (plant step + ``update``).
2. Lockstep speed: the ~60 s ``reach_to_mouth`` session at 1 kHz, as ``exort run --fast`` runs it (with
   the binary session record, ``exort.records.record``), and the loop alone. Target: at most 6 s.

Run: ``.venv/bin/python bench/bench_cycle.py [--controller adtsmc_exp] [--session reach_to_mouth]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import median_us, timed_calls

from exort.assembly.build import assemble, default_controller
from exort.records.record import RecordWriter
from exort.telemetry.ring import PHASES


def call_medians_us(session: str, controller: str) -> tuple[float, float, float]:
    """Medians of every ``plant.step``, ``controller.update`` and patient-torque call [µs], each timed on its
    own, over one lockstep session (−1 for the patient of a session without one)."""
    run = assemble(session=session, controller=controller, fast=True)
    joints = run.loop.joints
    plant_ns = timed_calls(joints.plant, "step")  # type: ignore[attr-defined]
    update_ns = timed_calls(run.loop.controller, "update")
    patient = joints.patient  # type: ignore[attr-defined]
    patient_ns = timed_calls(patient, "torque") if patient is not None else [-1000]
    run.loop.run()
    joints.shutdown()
    return tuple(statistics.median(ns) / 1e3 for ns in (plant_ns, update_ns, patient_ns))  # type: ignore[return-value]


def still_plant_us(session: str, controller: str) -> float:
    """Median plant step [µs] held still at the session's first pose by its gravity torque, with no patient."""
    run = assemble(session=session, controller=controller, fast=True)
    plant = run.loop.joints.plant  # type: ignore[attr-defined]
    plant.set_brakes(False)  # as while running (a braked plant takes the slower reduced-dynamics path)
    tau = run.loop.robot.gravity(plant.q)
    us = median_us(lambda: plant.step(tau, 1e-3), repeats=3000)
    run.loop.joints.shutdown()
    return us


def run_session(
    session: str, controller: str, record: bool
) -> tuple[float, float, float, dict[str, dict[str, float]], str]:
    """(wall s, process CPU s, simulated s, per-phase summary, outcome) of one full lockstep session."""
    run = assemble(session=session, controller=controller, fast=True)
    rec = None
    if record:
        rec = RecordWriter(run.loop.ring, Path(tempfile.mkdtemp(prefix="exort-bench-")))
        rec.start({"bench": True})
        run.loop.watch(rec)
    t0, c0 = time.perf_counter(), time.process_time()
    outcome = run.loop.run()
    if rec is not None:
        rec.close()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    run.loop.joints.shutdown()
    stats = run.loop.scheduler.stats.summary()
    return wall, cpu, run.loop.t, {"total": stats["compute_s"], **stats["phases_s"]}, outcome


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default=default_controller())
    ap.add_argument("--session", default="reach_to_mouth")
    args = ap.parse_args()

    wall_loop, cpu_loop, sim_s, phases, outcome = run_session(args.session, args.controller, record=False)
    wall_rec, cpu_rec, _, _, _ = run_session(args.session, args.controller, record=True)
    plant_us, law_us, patient_us = call_medians_us(args.session, args.controller)
    still_us = still_plant_us(args.session, args.controller)

    print(f"one cycle, {args.controller} on the simulator, lockstep, session {args.session} "
          f"({sim_s:.1f} s simulated, outcome: {outcome}):")
    for name in ("total", *PHASES):
        p = phases[name]
        print(f"  {name:<12} median {p['p50'] * 1e6:7.1f} µs   p99 {p['p99'] * 1e6:7.1f} µs")
    total = phases["total"]["p50"] * 1e6
    beside = (f"the patient's torque model, also inside 'write': {patient_us:.1f} µs" if patient_us >= 0
              else "no simulated patient")
    print(f"  plant step in the session (5 sub-steps of ABA, inside 'write'): median {plant_us:.1f} µs; "
          f"{beside} (a third run)")
    print(f"  whole cycle median {total:.1f} µs ({'within' if total <= 150 else 'OVER'} the 150 µs target); "
          f"without the plant ≈ {total - plant_us:.1f} µs")
    ratio = total / (plant_us + law_us)
    print(f"  {args.controller}.update median {law_us:.1f} µs (the third run); cycle / (plant + update) = {ratio:.2f} "
          f"({'within' if ratio <= 2.0 else 'OVER'} the 2 × target of a therapy session)")
    print(f"  (a plant held still at one pose, no patient: {still_us:.1f} µs, cycle / (that + update) = "
          f"{total / (still_us + law_us):.2f}; each timed call's median includes its timer's ~0.1 µs)")
    print(f"lockstep session of {sim_s:.1f} s at 1 kHz:")
    for label, wall, cpu in (("as exort run --fast (with the record)", wall_rec, cpu_rec),
                             ("loop alone", wall_loop, cpu_loop)):
        per60 = wall * 60.0 / sim_s
        print(f"  {label:<40} {wall:6.2f} s wall = {sim_s / wall:5.1f}× real time "
              f"({per60:.2f} s per 60 s; {'within' if per60 <= 6.0 else 'OVER'} the 6 s target); "
              f"{cpu:6.2f} s of process CPU")
    print("  (wall time includes preemption by other processes on a shared machine; CPU time does not)")


if __name__ == "__main__":
    main()
