"""What the loop's telemetry row could cost at the least on this host: the real-time loop with its row fill
replaced by smaller ones, alternately in one process.

The loop's ``telemetry`` phase (``ControlLoop._sample``, ``RowWriter``: the row written in place in the slot) is
compared with fills that do less, each a ``ControlLoop`` subclass overriding ``_sample``:

- ``none``: no row at all (the call only): the floor of anything the loop does after its write.
- ``seqlock``: ``Ring.begin`` and ``Ring.publish`` only.
- ``scalars``: the seqlock plus the loop's ``struct.pack_into`` of the 17 scalars and phase times (the same
  reads of the loop's counters and times; constants for the codes the loop looks up).
- ``one_copy``: the seqlock plus one copy of a fully formed row (the cost if every source wrote its values
  into one staging row itself, and the loop only copied that row into the slot).
- ``loop``: the loop's own fill (scalars, then one ``concatenate`` of every per-joint channel and the
  controller's diagnostics).

None of the reduced fills is a working row (the readers would see stale or meaningless columns): this is
a measurement of the host, not an alternative. Each run is the default session at 1 kHz, real time, with
the real-time settings of ``exort run`` (``configs/deploy/sim.yaml``), a pass-through supervisor and no
telemetry consumers. The telemetry phase of every cycle is read in ``on_cycle`` (outside the timed phases).
Prints, per fill, the median over runs of the phase's median [µs].

Run: ``.venv/bin/python bench/bench_row_floor.py [--rounds 4] [--cycles 3000]`` (about rounds × 5 × 4 s).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import row

from exort.assembly.build import assemble
from exort.loop.control_loop import ControlLoop
from safety.pass_through import PassThroughSupervisor


class NoRow(ControlLoop):
    def _sample(self, *args: Any) -> None:
        pass


class Seqlock(ControlLoop):
    def _sample(self, *args: Any) -> None:
        self.ring.begin()
        self.ring.publish()


class Scalars(ControlLoop):
    def _sample(self, state: Any, verdict: Any, action: Any, ref: Any, tau: Any, cmd: Any, status: Any,
                times: tuple[int, int, int, int, int]) -> None:
        ring, rows = self.ring, self._rows
        slot = ring.begin()
        read, safety, reference, control, write = times
        rows._pack_head(
            rows._ring_bytes, slot * rows._row_nbytes, self.cycle, self.t, state.stamp_ns * 1e-9, 1.0, 0, 0,
            -1, -1, -1, self.scheduler.stats.overruns, self.scheduler.lateness_s, read * 1e-9, safety * 1e-9,
            reference * 1e-9, control * 1e-9, write * 1e-9, self._telemetry_ns * 1e-9,
        )
        ring.publish()


class OneCopy(ControlLoop):
    staging: np.ndarray

    def _sample(self, *args: Any) -> None:
        ring = self.ring
        ring.buffer[ring.begin()] = self.staging
        ring.publish()


FILLS: dict[str, type[ControlLoop]] = {
    "none": NoRow, "seqlock": Seqlock, "scalars": Scalars, "one_copy": OneCopy, "loop": ControlLoop,
}


def one_run(fill: type[ControlLoop], cycles: int) -> float:
    """One real-time run with ``fill``; the median of its telemetry phase [µs] after 200 start-up cycles."""
    run = assemble(fast=False)
    loop = fill(run.loop.joints, run.loop.controller, run.loop.reference,
                PassThroughSupervisor(run.loop.robot.torque_peak), run.loop.robot, run.loop.scheduler)
    if isinstance(loop, OneCopy):
        loop.staging = np.random.default_rng(0).random(loop.layout.width)
    phase_ns: list[int] = []
    try:
        loop.run(max_cycles=cycles, on_cycle=lambda lp: phase_ns.append(lp._telemetry_ns), every=1)
    finally:
        loop.joints.shutdown()
    return float(np.median(phase_ns[200:])) / 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=4, help="rounds, each running every fill once (default 4)")
    ap.add_argument("--cycles", type=int, default=3000, help="cycles per run (default 3000)")
    args = ap.parse_args()
    results: dict[str, list[float]] = {name: [] for name in FILLS}
    for r in range(args.rounds):
        for name, fill in FILLS.items():
            results[name].append(one_run(fill, args.cycles))
            print(f"  round {r + 1}, {name:>8}: telemetry phase median {results[name][-1]:.2f} µs", file=sys.stderr)
    print(f"1 kHz real time, default session, {args.rounds} rounds × {args.cycles} cycles per fill, fills alternating")
    for name, values in results.items():
        print(row(f"telemetry phase, {name}", statistics.median(values), "µs",
                  f"(runs {min(values):.1f} .. {max(values):.1f})"))


if __name__ == "__main__":
    main()
