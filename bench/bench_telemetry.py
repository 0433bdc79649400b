"""What telemetry costs the control loop: the same session at 1 kHz, real time, with telemetry off and on.

Modes (``--modes``, default ``off,on``), run alternately in one process (off, on, off, on, ...), so each
round's modes see about the same machine:

- ``off``: no telemetry consumer at all (no session record, no Rerun writer, no flight recorder). The loop
  still fills its row (it always does), but that phase is left out of this mode's cycle time: "off" is the
  cycle without any telemetry work.
- ``record``: the session record only (``exort run --rerun off``, minus the flight recorder).
- ``on``: session record + Rerun writer saving an .rrd + flight recorder (``exort run``'s default on a
  headless machine), cycle time with the telemetry phase.

Every run uses a pass-through supervisor (``one_run``), so every cycle is under control. "Added to the
control cycle" (target: at most 5 µs median) is the loop's own telemetry work (the ``telemetry`` phase:
writing the row into the ring slot, the amortised fold of the run totals) plus what the consumers cost the
loop's other phases by contention (CPU, caches, GIL). It is given two ways: the median over rounds of
(median cycle time of ``on`` − median of ``off``) of the same round (paired: slow drifts of the machine's
load cancel), and split into the telemetry phase's median and the change of the other phases' medians.

Per mode it prints the cycle compute time (from the loop's own per-cycle ``time.*`` channels) median and
p99 [µs], every phase's median, the period jitter p99 from the scheduler (median over runs; target: ``on``
at most 10 % above ``off``) and the overruns; with the record, its rows dropped; for ``on`` also the Rerun
writer's rows written and dropped (target: 0 dropped), its writer process's CPU share (after start-up) and
its capacity in rows per CPU second (1000 needed at 1 kHz). Every consumer runs in its own child process
(``exort.telemetry.child``); in the loop's process only their 10 Hz feeds of the safety events remain.

The loop runs with the real-time settings of ``exort run`` on the simulator (``configs/deploy/sim.yaml``:
SCHED_FIFO 80 where the OS grants it, as a deployment on the controller PC: docs/deploy.md). ``--fifo
PRIORITY`` asks for another priority and ``--fifo off`` runs the loop under the normal policy; ``--cpu INDEX``
moves the loop's thread to that CPU and everything else to the others (docs/deploy.md's isolated CPU). The
writer processes are started before and keep the normal policy (the session record's) or SCHED_IDLE (the
Rerun writer's and the flight recorder's) either way. The header line says what the loop got; a priority
asked for with ``--fifo`` and refused ends the bench.

Run: ``.venv/bin/python bench/bench_telemetry.py [--seconds 5] [--rounds 6] [--modes off,record,on]
[--fifo 80|off] [--cpu 1]`` (about rounds × modes × (seconds + 2) s of wall time). This VM deschedules
processes for 50-350 ms several times a minute and other users share the 2 cores: compare distributions of
one run, never maxima, never runs.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import row

from exort.commands.run import assemble
from exort.loop.control_loop import ControlLoop
from exort.loop.scheduler import Scheduler
from exort.records.record import SessionRecord
from exort.telemetry.ring import PHASES
from exort.telemetry.run_telemetry import SessionTelemetry
from exort.telemetry.sinks import SinkSpec
from safety.pass_through import PassThroughSupervisor

MODES = ("off", "record", "on")


def one_run(seconds: float, mode: str, folder: Path, fifo: int | Literal["off"] | None = None,
            cpu: int | None = None) -> dict[str, Any]:
    """One real-time run of the default session for ``seconds`` in ``mode`` (the loop's thread under SCHED_FIFO
    priority ``fifo``, under the normal policy if ``"off"``, as the deploy config says if None; on CPU ``cpu``
    if given); the loop's figures and the writer's.

    The loop gets a pass-through supervisor: on a loaded machine the safety monitors (overrun streak,
    tracking error after a VM stall) stop some runs and not others, and a stopped loop does other work.
    """
    run = assemble(fast=False)
    config = run.loop.scheduler.config
    prio = config.fifo_priority if fifo is None else None if fifo == "off" else fifo
    sched = Scheduler(replace(config, fifo_priority=prio, cpus=config.cpus if cpu is None else (cpu,)))
    loop = ControlLoop(run.loop.joints, run.loop.controller, run.loop.reference,
                       PassThroughSupervisor(run.loop.robot.torque_peak), run.loop.robot, sched)
    bench = loop.ring.reader("bench")  # the loop's own per-cycle phase times, drained as we go
    record = tel = None
    if mode in ("record", "on"):
        record = SessionRecord(loop.ring, folder / "record")
        record.start({"session": run.session.name})
        loop.watch(record)
    if mode == "on":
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
    phases: list[np.ndarray] = []

    def collect(_: object) -> None:
        rows, _dropped = bench.drain()
        if len(rows) > 1:
            # time.telemetry of row k is the previous cycle's: pair it with the previous row's other phases;
            # only cycles under control (a stopped loop does less work and would skew the comparison)
            ctl = rows[:-1, act_col] == 0.0
            block = rows[:-1, cols]
            block[:, -1] = rows[1:, tel_col]
            phases.append(block[ctl])

    cycles = round(seconds * run.rate_hz)
    try:
        outcome = loop.run(max_cycles=cycles, on_cycle=collect, every=200)
    finally:
        loop.joints.shutdown()
        if record is not None:
            record.close()
        if tel is not None:
            tel.close()
    stats = loop.scheduler.stats.summary()
    ph = np.concatenate(phases)[100:] * 1e6  # skip the start-up cycles
    # "off" has no telemetry: its cycle is the other phases only
    compute = ph[:, :-1].sum(axis=1) + (ph[:, -1] if mode != "off" else 0.0)
    out: dict[str, Any] = {
        "outcome": outcome,
        "control_cycles": int(ph.shape[0]),
        "compute_us": compute,
        "phases_us": ph,
        "jitter_p99_us": stats["jitter_s"]["p99"] * 1e6,
        "overruns": stats["overruns"],
        "cycles": stats["cycles"],
        "realtime": ", ".join(sched.applied) or "normal policy",
        "refused": sched.realtime_warning,
    }
    if record is not None:
        out["record_dropped"] = record.dropped
    if tel is not None:
        out["writer"] = tel.summary()["rerun"]
        out["wall_s"] = seconds
    return out


def fifo_arg(text: str) -> int | Literal["off"]:
    """``--fifo``: a SCHED_FIFO priority 1-99, or ``off`` (the normal policy)."""
    if text == "off":
        return "off"
    if not text.isdigit() or not 1 <= int(text) <= 99:
        raise argparse.ArgumentTypeError(f"expected a priority 1-99 or off, not {text!r}")
    return int(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="seconds per run (default 5)")
    ap.add_argument("--rounds", type=int, default=6, help="rounds of alternating runs (default 6)")
    ap.add_argument("--modes", default="off,on", help=f"comma-separated, first is the baseline: {', '.join(MODES)}")
    ap.add_argument("--fifo", type=fifo_arg, default=None, metavar="PRIORITY|off",
                    help="the loop's SCHED_FIFO priority (1-99), or off for the normal policy "
                         "(default: configs/deploy/sim.yaml's, as exort run)")
    ap.add_argument("--cpu", type=int, default=None, metavar="INDEX",
                    help="run the loop's thread on this CPU and everything else on the others, as a deployment does")
    args = ap.parse_args()
    if args.cpu is not None:
        allowed = os.sched_getaffinity(0)
        others = allowed - {args.cpu}
        if args.cpu not in allowed or not others:
            ap.error(f"--cpu {args.cpu}: give one of the CPUs {sorted(allowed)}, with at least one left for the rest")
        os.sched_setaffinity(0, others)  # the writer processes and the feed threads, started later, inherit it
    modes = args.modes.split(",")
    if len(modes) < 2 or not set(modes) <= set(MODES) or len(set(modes)) != len(modes):
        ap.error(f"--modes: two or more of {', '.join(MODES)}, each once")
    results: dict[str, list[dict[str, Any]]] = {m: [] for m in modes}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for mode in modes:
                folder = Path(tmp) / f"r{r}-{mode}"
                folder.mkdir()
                t0 = time.perf_counter()
                res = one_run(args.seconds, mode, folder, args.fifo, args.cpu)
                if res["refused"] and args.fifo is not None:
                    ap.exit(1, f"bench_telemetry: --fifo {args.fifo}: {res['refused']}\n")
                print(f"  round {r + 1}, {mode:>6}: {res['cycles']} cycles ({res['control_cycles']} timed) in "
                      f"{time.perf_counter() - t0:.1f} s, compute median {np.median(res['compute_us']):.1f} µs, "
                      f"jitter p99 {res['jitter_p99_us']:.1f} µs, overruns {res['overruns']}, {res['outcome']}",
                      file=sys.stderr)
                results[mode].append(res)
    print(f"1 kHz real time, default session, {args.rounds} rounds × {args.seconds:g} s per mode, modes alternating; "
          f"loop: {results[modes[0]][0]['realtime']}")
    for mode in modes:
        rs = results[mode]
        c = np.concatenate([x["compute_us"] for x in rs])
        print(f"telemetry {mode}")
        print(row("cycle compute, median", float(np.median(c)), "µs", "(off: without the telemetry phase)"))
        print(row("cycle compute, p99", float(np.percentile(c, 99)), "µs"))
        per_phase = np.median(np.concatenate([x["phases_us"] for x in rs]), axis=0)
        print("  phase medians [µs]: " + ", ".join(f"{p} {v:.1f}" for p, v in zip(PHASES, per_phase, strict=True)))
        print(row("period jitter p99 (median of runs)", statistics.median(x["jitter_p99_us"] for x in rs), "µs"))
        print(row("overruns (total)", float(sum(x["overruns"] for x in rs)), ""))
        if mode in ("record", "on"):
            print(row("session record rows dropped", float(sum(x["record_dropped"] for x in rs)), "", "target 0"))
        if mode == "on":
            rows = sum(x["writer"]["rows"] for x in rs)
            dropped = sum(x["writer"]["dropped"] for x in rs)
            wall = sum(x["wall_s"] for x in rs)
            print(row("Rerun writer rows written", float(rows), ""))
            print(row("Rerun writer rows dropped", float(dropped), "", "target 0"))
            child = sum(float(x["writer"]["cpu_s"]) for x in rs)
            startup = statistics.median(float(x["writer"]["startup_cpu_s"]) for x in rs)
            print(row("writer process CPU share of one core", 100 * child / wall, "%", "(after start-up)"))
            print(row("writer process start-up CPU", startup, "s", "(imports, sinks; once per run)"))
            print(row("writer process capacity", rows / child if child else float("nan"), "rows/s",
                      "per CPU second (1000 needed)"))
    base = modes[0]
    for mode in modes[1:]:
        pairs = list(zip(results[base], results[mode], strict=True))
        added = [float(np.median(b["compute_us"]) - np.median(a["compute_us"])) for a, b in pairs]
        jitter = [100 * (b["jitter_p99_us"] / a["jitter_p99_us"] - 1) for a, b in pairs if a["jitter_p99_us"]]
        ph_a = np.median(np.concatenate([x["phases_us"] for x in results[base]]), axis=0)
        ph_b = np.median(np.concatenate([x["phases_us"] for x in results[mode]]), axis=0)
        print(f"{mode} − {base} (paired by round)")
        print(row("cycle compute median added, median of rounds", statistics.median(added), "µs", "target ≤ 5"))
        print(row("  rounds (min .. max)", min(added), "µs", f".. {max(added):.2f} µs"))
        print(row("  of which: telemetry phase median", float(ph_b[-1]), "µs", "(the loop's own work)"))
        print(row("  of which: other phases' medians change", float(ph_b[:-1].sum() - ph_a[:-1].sum()), "µs",
                  "(contention)"))
        print(row("period jitter p99 change, median of rounds", statistics.median(jitter), "%", "target ≤ +10"))
        print(row("  rounds (min .. max)", min(jitter), "%", f".. {max(jitter):+.1f} %"))
        jb = statistics.median(x["jitter_p99_us"] for x in results[base])
        jm = statistics.median(x["jitter_p99_us"] for x in results[mode])
        print(row("period jitter p99 change, medians of runs", 100 * (jm / jb - 1), "%"))


if __name__ == "__main__":
    main()
