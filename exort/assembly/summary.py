"""The end-of-session summary of ``exort run``: the JSON-ready dict and its printed lines.

``summarise`` collects the session, the loop's totals and the scheduler's statistics (``summary.json``
of the record, ``--json``); ``format_summary`` and ``format_safety`` print it as a small table and the
safety lines (a driver prints its own section: ``hal.factory.DriverPlan.format_summary``). Units: errors
in rad (printed in degrees), torques in N·m, times in s (jitter printed in µs). After the run only.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from exort.assembly.build import Assembled


def summarise(run: Assembled, outcome: str, wall_s: float) -> dict[str, Any]:
    """The end-of-session summary (JSON-ready)."""
    loop, ref, sess = run.loop, run.reference, run.session
    base = loop.summary()
    sched = base.pop("scheduler")
    return {
        "session": sess.name,
        "session_file": sess.source,
        "patient": sess.patient.name,
        "controller": run.controller_name,
        "backend": run.backend,
        "policy": run.policy,
        "rate_hz": run.rate_hz,
        "outcome": outcome,
        "wall_s": wall_s,
        "repetitions_done": ref.repetitions_done,
        "repetitions_planned": sess.repetitions,
        **base,
        "overruns": sched["overruns"],
        "skipped_cycles": sched["skipped"],
        "jitter_s": sched["jitter_s"],
        "lateness_s": sched["lateness_s"],
        "compute_s": sched["compute_s"],
        "phases_s": sched["phases_s"],
        "realtime": {"applied": loop.scheduler.applied, "warning": loop.scheduler.realtime_warning},
        "interaction": [{"mode": m.name, "gains": [g.tolist() for g in getattr(m, "gains", [])]}
                        for m in getattr(loop.reference, "modes", [])],
    }


def format_summary(s: dict[str, Any]) -> str:
    """The summary as a small text table."""
    lines = [
        f"session {s['session']} ({s['outcome']}): {s['duration_s']:.1f} s simulated/run in {s['wall_s']:.1f} s wall, "
        f"{s['repetitions_done']}/{s['repetitions_planned']} repetitions, controller {s['controller']}, "
        f"{s['policy']} at {s['rate_hz']:g} Hz",
        f"{'joint':<20}{'RMS err [°]':>12}{'peak err [°]':>13}{'peak τ [N·m]':>14}",
    ]
    for j in s["rms_error_rad"]:
        lines.append(
            f"{j:<20}{math.degrees(s['rms_error_rad'][j]):>12.3f}{math.degrees(s['peak_error_rad'][j]):>13.3f}"
            f"{s['peak_torque_nm'][j]:>14.2f}"
        )
    jit = s["jitter_s"]
    lines.append(
        f"overruns {s['overruns']} (skipped {s['skipped_cycles']}), jitter p50/p99/max "
        f"{jit['p50'] * 1e6:.0f}/{jit['p99'] * 1e6:.0f}/{jit['max'] * 1e6:.0f} µs, "
        f"compute p50 {s['compute_s']['p50'] * 1e6:.0f} µs"
        + ("" if s["policy"] == "lockstep"  # lockstep applies no real-time settings
           else f", loop under {', '.join(s['realtime']['applied']) or 'the normal policy'}")
    )
    return "\n".join(lines)


def format_safety(s: dict[str, Any]) -> str:
    """The safety lines of the summary: final state, faults, drills."""
    safety = s.get("safety", {})
    faults = [e for e in safety.get("events", []) if e["kind"] == "fault"]
    lines = [f"safety: final state {safety.get('final_state')}, {len(faults)} fault(s)"
             + (f"; latched: {'; '.join(safety['latched_causes'])}" if safety.get("latched_causes") else "")]
    lines += [f"  cycle {e['cycle']}: {e['message']} -> {e['reaction']}" for e in faults[:10]]
    for d in s.get("faults_injected", []):
        found = (f"detected in cycle {d['detected_cycle']} ({d['latency_cycles']} after) by {d['detected_by']}, "
                 f"{d['reaction']}" if d["detected_cycle"] is not None else "NOT detected")
        lines.append(f"  drill {d['inject']}: injected in cycle {d['inject_cycle']}, {found}; final {d['final_state']}")
        lines.append(f"    {'passed' if d['passed'] else 'FAILED'}: {d['verdict']}")
    return "\n".join(lines)
