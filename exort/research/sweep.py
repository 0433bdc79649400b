"""Monte-Carlo robustness sweep (``exort sweep``): model errors, disturbance and sensor noise.

Each sample draws, from one seeded generator (so a sweep is repeatable and every controller sees the
same samples)::

    length_scale  ~ U(0.8, 1.2)        link lengths ±20 % (replaces the scenario's own value)
    mass_scale    ~ U(0.7, 1.3)        link masses ±30 %
    payload       ~ U(0, 1) kg         at the hand
    disturbance   × U(0, 2)            the scenario's disturbance amplitude
    sensor noise  on with p = ½        σ_q = 0.1 mrad, σ_q̇ = 2 mrad/s (a 17-bit encoder and its
                                       differentiated velocity), with a per-sample seed

The runs (samples × controllers) are spread over all cores, or a Dask or Ray cluster
(``exort.research.executors``). The summary per
controller is the median and 95th percentile of ISE and CE over the runs that did not diverge, the
number that diverged and the number that failed (``exort.research.metrics.failure``: diverged, not
finite, or a peak error over 0.5 rad after 5 s). Each run is journalled as it finishes (``Journal``:
``runs.jsonl``, flushed and fsynced, valid JSON Lines: an undefined index is null with a
``null_reason``), so a sweep that is interrupted or crashes keeps what it computed and can be resumed.
Offline work, never in a real-time cycle.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from exort.research.executors import ExecutorSpec, run_tasks
from exort.research.metrics import failure, tracking_indices
from exort.research.scenario import Scenario
from hal.errors import ConfigError

NOISE_Q = 1e-4  # rad
NOISE_DQ = 2e-3  # rad/s


@dataclass(frozen=True)
class Sample:
    """One draw of the model error, disturbance and sensor model."""

    index: int
    length_scale: float
    mass_scale: float
    payload: float
    disturbance_scale: float
    noise: bool
    seed: int

    def apply(self, scenario: Scenario) -> Scenario:
        return scenario.replace(
            name=f"{scenario.name}#{self.index}", length_scale=self.length_scale, mass_scale=self.mass_scale,
            payload=self.payload, disturbance_scale=scenario.disturbance_scale * self.disturbance_scale,
            noise_q=NOISE_Q if self.noise else 0.0, noise_dq=NOISE_DQ if self.noise else 0.0, seed=self.seed,
        )


def draw_samples(n: int, seed: int) -> list[Sample]:
    """``n`` samples from ``seed`` (see the module docstring)."""
    rng = np.random.default_rng(seed)
    return [
        Sample(i, float(rng.uniform(0.8, 1.2)), float(rng.uniform(0.7, 1.3)), float(rng.uniform(0.0, 1.0)),
               float(rng.uniform(0.0, 2.0)), bool(rng.random() < 0.5), int(rng.integers(2**31)))
        for i in range(n)
    ]


@dataclass(frozen=True)
class Run:
    """The outcome of one controller on one sample (``failure``: why it failed, None if it did not)."""

    controller: str
    sample: int
    ise: float
    ce: float
    diverged: bool
    failure: str | None

    @property
    def failed(self) -> bool:
        return self.failure is not None


def _run_one(task: tuple[Scenario, str, Sample]) -> Run:
    from exort.research.simulate import simulate

    scenario, controller, sample = task
    r = simulate(sample.apply(scenario), controller)
    why = failure(r.t, r.q, r.q_d, r.tau, r.diverged)
    if r.diverged:
        return Run(controller, sample.index, math.nan, math.nan, True, why)
    ix = tracking_indices(r.t, r.q, r.q_d, r.tau)
    return Run(controller, sample.index, ix["ISE"], ix["CE"], False, why)


def run_sweep(scenario: Scenario, controllers: Sequence[str], samples: Sequence[Sample],
              workers: int | None = None, report: Callable[[int, int, float], None] | None = None,
              done: Sequence[Run] = (), on_run: Callable[[Run], None] | None = None,
              executor: ExecutorSpec | None = None) -> list[Run]:
    """Every controller on every sample, in parallel on ``executor`` (default: ``workers`` local processes),
    except the runs in ``done`` (a resumed sweep's); ``on_run(run)`` for each new run as it finishes (the
    journal), then ``report(finished, total, elapsed_s)`` (``finished`` counts ``done`` too). Returns every run,
    ``done`` included, by controller then sample."""
    have = {(r.controller, r.sample) for r in done}
    tasks = [(scenario, c, s) for s in samples for c in controllers if (c, s.index) not in have]
    total = len(samples) * len(controllers)
    spec = executor or ExecutorSpec("local", workers or os.cpu_count() or 1)
    runs: list[Run] = list(done)
    t0 = time.perf_counter()
    for _, run in run_tasks(_run_one, tasks, spec):
        runs.append(run)
        if on_run:
            on_run(run)
        if report:
            report(len(runs), total, time.perf_counter() - t0)
    order = {c: i for i, c in enumerate(controllers)}
    return sorted(runs, key=lambda r: (order[r.controller], r.sample))


def _record(run: Run) -> dict[str, object]:
    """A run as one journal line: ISE and CE null where not finite, with ``null_reason``."""
    rec: dict[str, object] = {"controller": run.controller, "sample": run.sample}
    for key, value in (("ise", run.ise), ("ce", run.ce)):
        rec[key] = value if math.isfinite(value) else None
    if rec["ise"] is None or rec["ce"] is None:
        rec["null_reason"] = "diverged: the run was cut short" if run.diverged else "not finite"
    rec.update(diverged=run.diverged, failed=run.failed, failure=run.failure)
    return rec


def _run_of(rec: dict[str, Any]) -> Run:
    """The run of a journal line (``_record``'s inverse: null is NaN)."""
    ise, ce, why = rec["ise"], rec["ce"], rec["failure"]
    return Run(str(rec["controller"]), int(rec["sample"]), math.nan if ise is None else float(ise),
               math.nan if ce is None else float(ce), bool(rec["diverged"]), None if why is None else str(why))


class Journal:
    """``runs.jsonl``: a header line naming the sweep (scenario and controller files by SHA-256, seed,
    samples), then one JSON line per finished run, flushed and fsynced as it is added.

    Args:
        path: the journal file.
        header: what identifies the sweep (``sweep_header``); a resumed journal must carry the same.
    """

    def __init__(self, path: Path, header: dict[str, object]) -> None:
        self.path = path
        self.header = header
        self._fh: IO[str] | None = None

    def resume(self) -> list[Run]:
        """The runs of an existing journal of the same sweep (a last line cut short by a crash is dropped).

        Raises:
            ConfigError: naming the file when it is missing, not a journal, or of another sweep (naming the
                first field that differs).
        """
        if not self.path.is_file():
            raise ConfigError(f"{self.path}: no journal to resume (run the sweep without --resume)")
        lines = [line for line in self.path.read_text().splitlines() if line.strip()]
        try:
            header = json.loads(lines[0]) if lines else None
        except json.JSONDecodeError:
            header = None
        if not isinstance(header, dict) or "exort_sweep" not in header:
            raise ConfigError(f"{self.path}: not a sweep journal")
        for key, value in self.header.items():
            if header.get(key) != value:
                raise ConfigError(f"{self.path}: journal of another sweep: {key} was {header.get(key)!r}, now "
                                  f"{value!r}; run without --resume to start over")
        runs = []
        for number, line in enumerate(lines[1:], start=2):
            try:
                runs.append(_run_of(json.loads(line)))
            except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                if number == len(lines):
                    break  # cut short by the crash that stopped the sweep
                raise ConfigError(f"{self.path}: line {number} is not a run") from None
        return runs

    def open(self, runs: Sequence[Run] = ()) -> None:
        """Start the file afresh: the header and ``runs`` (those resumed); then ``add`` appends."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = self.path.open("w")
        self._fh.write(json.dumps(self.header) + "\n")
        for run in runs:
            self.add(run)

    def add(self, run: Run) -> None:
        """Append one run and make it durable (flush + fsync: a run costs seconds, this microseconds)."""
        if self._fh is None:
            raise RuntimeError("Journal.add before Journal.open")
        self._fh.write(json.dumps(_record(run), allow_nan=False) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def sweep_header(scenario: str, scenario_file: Path, controller_files: Sequence[Path], controllers: Sequence[str],
                 samples: int, seed: int) -> dict[str, object]:
    """What identifies a sweep for ``Journal``: the scenario (its ``source``, a family member's with ``#K``) and
    its file's and the controller files' SHA-256, the controller names, the sample count and the seed."""
    def digest(p: Path) -> str:
        return hashlib.sha256(p.read_bytes()).hexdigest()

    return {"exort_sweep": 2, "scenario": scenario, "scenario_sha256": digest(scenario_file),
            "controllers": list(controllers), "controller_sha256": [digest(p) for p in controller_files],
            "samples": samples, "seed": seed}


@dataclass(frozen=True)
class Summary:
    """Per-controller statistics over the non-diverged runs, and the counts of diverged and failed runs."""

    controller: str
    runs: int
    diverged: int
    failed: int
    ise_median: float
    ise_p95: float
    ce_median: float
    ce_p95: float


def summarise(runs: Sequence[Run], controllers: Sequence[str]) -> list[Summary]:
    out = []
    for c in controllers:
        mine = [r for r in runs if r.controller == c]
        ok = [r for r in mine if not r.diverged]
        ise = np.array([r.ise for r in ok])
        ce = np.array([r.ce for r in ok])

        def stat(a: np.ndarray, p: float) -> float:
            return float(np.percentile(a, p)) if a.size else math.nan

        out.append(Summary(c, len(mine), len(mine) - len(ok), sum(r.failed for r in mine), stat(ise, 50), stat(ise, 95),
                           stat(ce, 50), stat(ce, 95)))
    return out


def markdown(summaries: Sequence[Summary], title: str) -> str:
    lines = [f"# {title}", "",
             "| Controller | runs | diverged | failed | ISE median | ISE p95 | CE median | CE p95 |",
             "|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        lines.append(f"| {s.controller} | {s.runs} | {s.diverged} | {s.failed} | {s.ise_median:.4g} | "
                     f"{s.ise_p95:.4g} | {s.ce_median:.4g} | {s.ce_p95:.4g} |")
    return "\n".join(lines) + "\n"


def write_outputs(runs: Sequence[Run], summaries: Sequence[Summary], samples: Sequence[Sample],
                  out_dir: Path, title: str) -> list[Path]:
    """table.md, runs.csv (every run with its sample; an undefined index empty) and boxplot.png (ISE and CE per
    controller)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    md = out_dir / "table.md"
    md.write_text(markdown(summaries, title))
    by_index = {s.index: s for s in samples}
    csv_path = out_dir / "runs.csv"
    with csv_path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["controller", "sample", "length_scale", "mass_scale", "payload", "disturbance_scale", "noise",
                    "ISE", "CE", "diverged", "failed", "failure"])
        for r in runs:
            s = by_index[r.sample]
            w.writerow([r.controller, r.sample, s.length_scale, s.mass_scale, s.payload, s.disturbance_scale,
                        s.noise, *(v if math.isfinite(v) else "" for v in (r.ise, r.ce)), r.diverged, r.failed,
                        r.failure or ""])
    names = [s.controller for s in summaries]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, key, label in ((axes[0], "ise", "ISE [rad² s]"), (axes[1], "ce", "CE [(N·m)² s]")):
        data = [[getattr(r, key) for r in runs if r.controller == c and not r.diverged] or [math.nan] for c in names]
        ax.boxplot(data, whis=(5, 95), showfliers=True)
        ax.set_xticks(range(1, len(names) + 1), names, rotation=30, ha="right")
        ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_title(f"{title}: whiskers 5-95 %; diverged runs excluded")
    fig.tight_layout()
    png = out_dir / "boxplot.png"
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return [md, csv_path, png]
