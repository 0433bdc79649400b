"""What live telemetry costs the control loop: the same session at 1 kHz, real time, telemetry off and on.

"off": the loop with its session record only (``exort run --rerun off``, minus the flight recorder).
Both run the loop with a pass-through supervisor (``one_run``), so every cycle is under control.
"on": the same plus the Rerun writer saving an .rrd and the flight recorder (the default of ``exort run``
on a headless machine). The modes alternate (off, on, off, on, ...) in one process, so both see the same
machine. Per mode it prints:

- the cycle's compute time (all phases, from the loop's own per-cycle ``time.*`` channels, cycles under
  control only), median and p99 [µs], and the difference on − off of the medians (target: at most 5 µs);
- the ``telemetry`` phase alone (the loop's sample + ring push), median [µs];
- the period jitter p99 [µs] from the scheduler (target: on at most 10 % above off) and the overruns;
- for "on": rows written and dropped by the Rerun writer (target: 0 dropped at 1 kHz), the CPU share of
  its forwarding thread in the loop's process and of its writer process, and the writer process's
  capacity in rows per CPU second (≥ 1000 needed);
- the median of every phase, to tell telemetry work from CPU contention (which slows every phase).

Run: ``.venv/bin/python bench/bench_telemetry.py [--seconds 10] [--rounds 2]`` (about rounds × 2 ×
seconds of wall time). The numbers depend on the load the other users of these 2 cores put on them:
compare the modes of one run, not runs.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import row

from exort.commands.run import assemble
from exort.record import SessionRecord
from exort.runtime import ControlLoop
from exort.telemetry.ring import PHASES
from exort.telemetry.session import SessionTelemetry
from exort.telemetry.sinks import SinkSpec
from safety.verdict import PassThroughSupervisor


def one_run(seconds: float, telemetry: bool, folder: Path) -> dict[str, Any]:
    """One real-time run of the default session for ``seconds``; the loop's figures and the writer's.

    The loop gets a pass-through supervisor: on a loaded machine the safety monitors (overrun streak,
    tracking error after a VM stall) stop some runs and not others, and a stopped loop does other work.
    """
    built = assemble(fast=False)
    run = built
    loop = ControlLoop(built.loop.joints, built.loop.controller, built.loop.reference,
                       PassThroughSupervisor(built.loop.robot.torque_peak), built.loop.robot, built.loop.scheduler)
    bench = loop.ring.reader("bench")  # the loop's own per-cycle phase times, drained as we go
    record = SessionRecord(loop.ring, folder / "record")
    record.start({"session": run.session.name})
    loop.watch(record)
    tel = None
    if telemetry:
        tel = SessionTelemetry(loop.ring, folder, [SinkSpec("save", str(folder / "telemetry.rrd"))],
                               rate_hz=run.rate_hz, recording_id=folder.name,
                               exercise_names=tuple(e.name for e in run.session.exercises))
        for w in tel.workers:
            loop.watch(w)
        tel.start()
    lay = loop.layout
    cols = [lay.channel(f"time.{p}").offset for p in PHASES]
    tel_col = lay.channel("time.telemetry").offset
    act_col = lay.channel("action").offset
    compute: list[np.ndarray] = []
    tel_phase: list[np.ndarray] = []
    phases: list[np.ndarray] = []

    def collect(_: object) -> None:
        rows, _dropped = bench.drain()
        if len(rows) > 1:
            # time.telemetry of row k is the previous cycle's: pair it with the previous row's other phases;
            # only cycles under control (a stopped loop does less work and would skew the comparison)
            ctl = rows[:-1, act_col] == 0.0
            compute.append((rows[:-1, cols[:-1]].sum(axis=1) + rows[1:, tel_col])[ctl])
            tel_phase.append(rows[1:, tel_col][ctl])
            phases.append(rows[:-1, cols][ctl])

    cycles = round(seconds * run.rate_hz)
    try:
        outcome = loop.run(max_cycles=cycles, on_cycle=collect, every=200)
    finally:
        loop.joints.shutdown()
        record.close()
        if tel is not None:
            tel.close()
    stats = loop.scheduler.stats.summary()
    c = np.concatenate(compute)[100:] * 1e6  # skip the start-up cycles
    out: dict[str, Any] = {
        "outcome": outcome,
        "control_cycles": int(c.size),
        "compute_us": c,
        "telemetry_us": np.concatenate(tel_phase)[100:] * 1e6,
        "phases_us": np.concatenate(phases)[100:] * 1e6,
        "jitter_p99_us": stats["jitter_s"]["p99"] * 1e6,
        "overruns": stats["overruns"],
        "cycles": stats["cycles"],
    }
    if tel is not None:
        s = tel.summary()["rerun"]
        out["writer"] = s
        out["wall_s"] = seconds
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="seconds per run (default 10)")
    ap.add_argument("--rounds", type=int, default=2, help="off/on pairs (default 2)")
    args = ap.parse_args()
    results: dict[bool, list[dict[str, Any]]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for mode in (False, True):
                folder = Path(tmp) / f"r{r}-{'on' if mode else 'off'}"
                folder.mkdir()
                t0 = time.perf_counter()
                res = one_run(args.seconds, mode, folder)
                print(f"  round {r + 1}, telemetry {'on ' if mode else 'off'}: {res['cycles']} cycles "
                      f"({res['control_cycles']} under control) in {time.perf_counter() - t0:.1f} s, "
                      f"jitter p99 {res['jitter_p99_us']:.1f} µs, overruns {res['overruns']}, {res['outcome']}",
                      file=sys.stderr)
                results[mode].append(res)
    med: dict[bool, float] = {}
    jit: dict[bool, float] = {}
    print(f"1 kHz real time, default session, {args.rounds} × {args.seconds:g} s per mode, modes alternating")
    for mode in (False, True):
        rs = results[mode]
        c = np.concatenate([x["compute_us"] for x in rs])
        med[mode] = float(np.median(c))
        jit[mode] = statistics.median(x["jitter_p99_us"] for x in rs)
        name = "on (save + flight recorder)" if mode else "off (record only)"
        print(f"telemetry {name}")
        print(row("cycle compute, median", med[mode], "µs"))
        print(row("cycle compute, p99", float(np.percentile(c, 99)), "µs"))
        print(row("telemetry phase (sample + push), median", float(np.median(
            np.concatenate([x["telemetry_us"] for x in rs]))), "µs"))
        per_phase = np.median(np.concatenate([x["phases_us"] for x in rs]), axis=0)
        print("  phase medians [µs]: " + ", ".join(f"{p} {v:.1f}" for p, v in zip(PHASES, per_phase, strict=True)))
        print(row("period jitter p99 (median of runs)", jit[mode], "µs"))
        print(row("overruns (total)", float(sum(x["overruns"] for x in rs)), ""))
        if mode:
            rows = sum(x["writer"]["rows"] for x in rs)
            dropped = sum(x["writer"]["dropped"] for x in rs)
            busy = sum(x["writer"]["busy_s"] for x in rs)
            cpu = sum(x["writer"]["cpu_s"] for x in rs)
            wall = sum(x["wall_s"] for x in rs)
            print(row("Rerun writer rows written", float(rows), ""))
            print(row("Rerun writer rows dropped", float(dropped), "", "target 0"))
            child = sum(float(x["writer"]["child_cpu_s"]) - float(x["writer"]["child_startup_cpu_s"]) for x in rs)
            startup = statistics.median(float(x["writer"]["child_startup_cpu_s"]) for x in rs)
            print(row("forwarder thread CPU share of one core", 100 * cpu / wall, "%", "(in the loop's process)"))
            print(row("forwarder wall share (incl. GIL waits)", 100 * busy / wall, "%"))
            print(row("writer process CPU share of one core", 100 * child / wall, "%", "(after start-up)"))
            print(row("writer process start-up CPU", startup, "s", "(imports, sinks; once per run)"))
            print(row("writer process capacity", rows / child if child else float("nan"), "rows/s",
                      "per CPU second (1000 needed)"))
    print("on − off")
    print(row("cycle compute median added", med[True] - med[False], "µs", "target ≤ 5"))
    print(row("period jitter p99 change", 100 * (jit[True] / jit[False] - 1) if jit[False] else float("nan"), "%",
              "target ≤ +10"))


if __name__ == "__main__":
    main()
