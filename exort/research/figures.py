"""The paper's figures, from ``SimResult``s: joint trajectories against the reference, torques, errors,
and any controller diagnostic (sliding surfaces, adaptive gains). PNG files; start-up/offline only.

Each figure is titled with the joint's name (``exort.labels.joint_title``: "Elbow flexion: position") and
the scenario, its axes carry their units, and its legend stands beside the axes, never over the traces.
The file names are the paper's: ``x3.png`` is joint 3's position, ``u3.png`` its torque, ``e3.png`` its
tracking error; ``s.png``, ``sigma.png``, ``K1.png``, ``K2.png`` the diagnostics of every plotted joint.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from exort.labels import joint_title
from exort.research.simulate import SimResult

#: the paper's figures show joints 3 and 5 (x₃, x₅): zero-based indices
PAPER_JOINTS = (2, 4)

#: tracking figure kind -> (what is plotted, y-axis label)
TRACKING_KINDS = {"x": ("position", "angle [rad]"), "u": ("torque", "torque [N·m]"),
                  "e": ("tracking error", "error q − q_d [rad]")}

#: diagnostics key -> (its name, its unit)
DIAGNOSTIC_LABELS = {
    "s": ("sliding surface s", "rad/s"),
    "sigma": ("sliding surface σ", "rad/s²"),
    "K1": ("reaching gain K₁", "rad/s³ (dynamic law), rad/s² (static)"),
    "K2": ("reaching gain K₂", "rad/s³ (dynamic law), rad/s² (static)"),
}


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _legend_beside(fig: plt.Figure) -> None:
    """One legend for the figure, right of the axes (constrained layout makes room for it)."""
    handles, labels = fig.axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside right upper", fontsize=7, frameon=False)


def tracking_figure(results: Sequence[SimResult], joint: int, joint_name: str, kind: str) -> plt.Figure:
    """One joint's ``kind`` ("x" position against the reference, "u" torque, "e" error) for every result."""
    what, ylabel = TRACKING_KINDS[kind]
    fig, ax = plt.subplots(figsize=(9, 3.6), layout="constrained")
    if kind == "x" and results:
        ax.plot(results[0].t, results[0].q_d[:, joint], "k--", lw=1.4, label="reference")
    for r in results:
        y = {"x": r.q[:, joint], "u": r.tau[:, joint], "e": r.e[:, joint]}[kind]
        ax.plot(r.t, y, lw=0.9, label=r.controller + (" (diverged)" if r.diverged else ""))
    scenario = results[0].scenario if results else ""
    ax.set(xlabel="time [s]", ylabel=ylabel, title=f"{joint_title(joint_name)}: {what} ({scenario})")
    ax.grid(alpha=0.3)
    _legend_beside(fig)
    return fig


def plot_tracking(results: Sequence[SimResult], out_dir: Path, joint_names: Sequence[str],
                  joints: Sequence[int] = PAPER_JOINTS) -> list[Path]:
    """x_j against its reference, u_j and e_j for each joint j: one PNG per quantity and joint."""
    out_dir.mkdir(parents=True, exist_ok=True)
    return [_save(tracking_figure(results, j, joint_names[j], kind), out_dir / f"{kind}{j + 1}.png")
            for j in joints for kind in TRACKING_KINDS]


def diagnostics_figure(results: Sequence[SimResult], key: str, joint_names: Sequence[str],
                       joints: Sequence[int] = PAPER_JOINTS) -> plt.Figure:
    """The diagnostic ``key`` of the given joints, one panel a joint, for every result that has it."""
    name, unit = DIAGNOSTIC_LABELS.get(key, (key, ""))
    fig, axes = plt.subplots(len(joints), 1, figsize=(9, 2.6 * len(joints)), sharex=True, squeeze=False,
                             layout="constrained")
    for ax, j in zip(axes[:, 0], joints, strict=True):
        for r in results:
            d = r.diagnostics[key]
            if d.shape[1] > j:
                ax.plot(r.t, d[:, j], lw=0.9, label=r.controller)
        ax.set_title(joint_title(joint_names[j]), fontsize=9, loc="left")
        ax.set_ylabel(f"{key} [{unit}]" if unit else key)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"{name[:1].upper() + name[1:]} ({results[0].scenario if results else ''})")
    _legend_beside(fig)
    return fig


def plot_diagnostics(results: Sequence[SimResult], out_dir: Path, keys: Sequence[str], joint_names: Sequence[str],
                     joints: Sequence[int] = PAPER_JOINTS) -> list[Path]:
    """For each diagnostics key present in any result (e.g. ``s``, ``sigma``, ``K1``): one PNG with the
    joints' traces of every controller that has it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for key in keys:
        having = [r for r in results if key in r.diagnostics]
        if having:
            written.append(_save(diagnostics_figure(having, key, joint_names, joints), out_dir / f"{key}.png"))
    return written
