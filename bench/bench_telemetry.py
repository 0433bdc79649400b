"""What telemetry costs the control loop: the same session at 1 kHz, real time, with telemetry off and on.

Modes (``--modes``, default ``off,on``; the first is the baseline), run alternately in one process so that
each round's modes see about the same machine: ``off`` (no telemetry consumer; the telemetry phase left out
of the cycle), ``record`` (the session record only) and ``on`` (record, Rerun writer saving an .rrd, flight
recorder). Every run has a pass-through supervisor, so every cycle is under control, and the real-time
settings of ``exort run`` on the simulator (``--fifo PRIORITY|off``, ``--cpu INDEX`` to change them).

Per mode: cycle compute median and p99 [µs], phase medians, period jitter p99, overruns, rows dropped and,
for ``on``, the Rerun writer's CPU share and capacity; per pairing with the baseline: the compute added
(target ≤ 5 µs median) and the jitter change (target ≤ +10 %), paired by round. What each figure means and
how to read it on a shared machine: ``docs/benchmarks.md``.

Run: ``.venv/bin/python bench/bench_telemetry.py [--seconds 5] [--rounds 6] [--modes off,record,on]
[--fifo 80|off] [--cpu 1]`` (about rounds × modes × (seconds + 2) s of wall time).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import row

from exort.assembly.build import Assembled, assemble
from exort.loop.control_loop import ControlLoop
from exort.loop.scheduler import Scheduler
from exort.records.record import RecordWriter
from exort.telemetry.ring import PHASES
from exort.telemetry.run_telemetry import SessionTelemetry
from exort.telemetry.sinks import SinkSpec
from safety.pass_through import PassThroughSupervisor

MODES = ("off", "record", "on")


def _bench_loop(run: Assembled, fifo: int | Literal["off"] | None, cpu: int | None) -> ControlLoop:
    """The assembled run's loop again, with a pass-through supervisor and the scheduler's real-time settings
    (``fifo``, ``cpu``) as asked."""
    config = run.loop.scheduler.config
    prio = config.fifo_priority if fifo is None else None if fifo == "off" else fifo
    sched = Scheduler(replace(config, fifo_priority=prio, cpus=config.cpus if cpu is None else (cpu,)))
    return ControlLoop(run.loop.joints, run.loop.controller, run.loop.reference,
                       PassThroughSupervisor(run.loop.robot.torque_peak), run.loop.robot, sched)


def _start_consumers(loop: ControlLoop, run: Assembled, mode: str,
                     folder: Path) -> tuple[RecordWriter | None, SessionTelemetry | None]:
    """The telemetry consumers of ``mode``, started and watched by the loop: the session record (``record``,
    ``on``) and the Rerun writer with the flight recorder (``on``)."""
    record = tel = None
    if mode in ("record", "on"):
        record = RecordWriter(loop.ring, folder / "record")
        record.start({"session": run.session.name})
        loop.watch(record)
    if mode == "on":
        tel = SessionTelemetry(loop.ring, folder, [SinkSpec("save", str(folder / "telemetry.rrd"))],
                               rate_hz=run.rate_hz, recording_id=folder.name,
                               exercise_names=tuple(e.name for e in run.session.exercises))
        for w in tel.workers:
            loop.watch(w)
        tel.start()
    return record, tel


def _phase_collector(loop: ControlLoop, phases: list[np.ndarray]) -> Callable[[object], None]:
    """An ``on_cycle`` hook that drains the loop's per-cycle phase times [s] of cycles under control into
    ``phases``, one block per call."""
    bench = loop.ring.reader("bench")  # the loop's own per-cycle phase times, drained as we go
    lay = loop.layout
    cols = [lay.channel(f"time.{p}").offset for p in PHASES]
    tel_col = lay.channel("time.telemetry").offset
    act_col = lay.channel("action").offset

    def collect(_: object) -> None:
        rows, _dropped = bench.drain()
        if len(rows) > 1:
            # time.telemetry of row k is the previous cycle's: pair it with the previous row's other phases;
            # only cycles under control (a stopped loop does less work and would skew the comparison)
            ctl = rows[:-1, act_col] == 0.0
            block = rows[:-1, cols]
            block[:, -1] = rows[1:, tel_col]
            phases.append(block[ctl])

    return collect


def one_run(seconds: float, mode: str, folder: Path, fifo: int | Literal["off"] | None = None,
            cpu: int | None = None) -> dict[str, Any]:
    """One real-time run of the default session for ``seconds`` in ``mode`` (the loop's thread under SCHED_FIFO
    priority ``fifo``, under the normal policy if ``"off"``, as the deploy config says if None; on CPU ``cpu``
    if given); the loop's figures and the writer's.

    The loop gets a pass-through supervisor: on a loaded machine the safety monitors (overrun streak,
    tracking error after a stall of the machine) stop some runs and not others, and a stopped loop does other work.
    """
    run = assemble(fast=False)
    loop = _bench_loop(run, fifo, cpu)
    phases: list[np.ndarray] = []
    collect = _phase_collector(loop, phases)
    record, tel = _start_consumers(loop, run, mode, folder)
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
        "realtime": ", ".join(loop.scheduler.applied) or "normal policy",
        "refused": loop.scheduler.realtime_warning,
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


def _parse_args() -> tuple[argparse.Namespace, list[str]]:
    """The command line, checked; ``--cpu`` moves this process (and the writers it starts) off that CPU."""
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
    return args, modes


def _run_rounds(args: argparse.Namespace, modes: list[str]) -> dict[str, list[dict[str, Any]]]:
    """``args.rounds`` rounds of one run per mode, alternating; each run's line goes to stderr."""
    results: dict[str, list[dict[str, Any]]] = {m: [] for m in modes}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for mode in modes:
                folder = Path(tmp) / f"r{r}-{mode}"
                folder.mkdir()
                t0 = time.perf_counter()
                res = one_run(args.seconds, mode, folder, args.fifo, args.cpu)
                if res["refused"] and args.fifo is not None:
                    sys.exit(f"bench_telemetry: --fifo {args.fifo}: {res['refused']}")
                print(f"  round {r + 1}, {mode:>6}: {res['cycles']} cycles ({res['control_cycles']} timed) in "
                      f"{time.perf_counter() - t0:.1f} s, compute median {np.median(res['compute_us']):.1f} µs, "
                      f"jitter p99 {res['jitter_p99_us']:.1f} µs, overruns {res['overruns']}, {res['outcome']}",
                      file=sys.stderr)
                results[mode].append(res)
    return results


def _print_mode(mode: str, rs: list[dict[str, Any]]) -> None:
    """One mode's figures over all its runs."""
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


def _print_paired(base: str, mode: str, results: dict[str, list[dict[str, Any]]]) -> None:
    """``mode`` against the baseline ``base``, round by round (each round's two runs saw about the same machine)."""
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


def main() -> None:
    args, modes = _parse_args()
    results = _run_rounds(args, modes)
    print(f"1 kHz real time, default session, {args.rounds} rounds × {args.seconds:g} s per mode, modes alternating; "
          f"loop: {results[modes[0]][0]['realtime']}")
    for mode in modes:
        _print_mode(mode, results[mode])
    for mode in modes[1:]:
        _print_paired(modes[0], mode, results)


if __name__ == "__main__":
    main()
