"""The paper's figures, from ``SimResult``s: joint trajectories against the reference, torques, errors,
and any controller diagnostic (sliding surfaces, adaptive gains). PNG files; start-up/offline only.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from exort.research.simulate import SimResult

#: the paper's figures show joints 3 and 5 (x₃, x₅): zero-based indices
PAPER_JOINTS = (2, 4)


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_tracking(results: Sequence[SimResult], out_dir: Path, joints: Sequence[int] = PAPER_JOINTS) -> list[Path]:
    """x_j against its reference, u_j and e_j for each joint j: one PNG per quantity and joint."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    scenario = results[0].scenario if results else ""
    for j in joints:
        label = j + 1
        for kind, ylabel in (("x", "position [rad]"), ("u", "torque [N·m]"), ("e", "error [rad]")):
            fig, ax = plt.subplots(figsize=(8, 3.6))
            if kind == "x" and results:
                ax.plot(results[0].t, results[0].q_d[:, j], "k--", lw=1.4, label="reference")
            for r in results:
                y = {"x": r.q[:, j], "u": r.tau[:, j], "e": r.e[:, j]}[kind]
                ax.plot(r.t, y, lw=0.9, label=r.controller + (" (diverged)" if r.diverged else ""))
            ax.set(xlabel="t [s]", ylabel=ylabel, title=f"{scenario}: {kind}{label}")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, ncol=2)
            written.append(_save(fig, out_dir / f"{kind}{label}.png"))
    return written


def plot_diagnostics(results: Sequence[SimResult], out_dir: Path, keys: Sequence[str],
                     joints: Sequence[int] = PAPER_JOINTS) -> list[Path]:
    """For each diagnostics key present in any result (e.g. ``s``, ``sigma``, ``K1``): one PNG with the
    joints' traces of every controller that has it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for key in keys:
        having = [r for r in results if key in r.diagnostics]
        if not having:
            continue
        fig, axes = plt.subplots(len(joints), 1, figsize=(8, 2.6 * len(joints)), sharex=True, squeeze=False)
        for ax, j in zip(axes[:, 0], joints, strict=True):
            for r in having:
                d = r.diagnostics[key]
                if d.shape[1] > j:
                    ax.plot(r.t, d[:, j], lw=0.9, label=r.controller)
            ax.set(ylabel=f"{key}{j + 1}")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        axes[-1, 0].set_xlabel("t [s]")
        fig.suptitle(f"{having[0].scenario}: {key}")
        written.append(_save(fig, out_dir / f"{key}.png"))
    return written
