"""The patient's contribution, per exercise and repetition, from a session record; and a patient's trend.

Per repetition (``repetition`` ≥ 0, cycles under control) of each exercise:

- ``mode``: the exercise's interaction mode (``meta.json``'s exercises);
- ``assistance_pct``: the robot's share of the positive work on the motion, 100·W_r/(W_r + W_p), with
  W_r = Σ max(τ_mode·q̇, 0)·h (the mode's torque on its virtual arm, which the arm follows) and
  W_p = Σ max(τ_int·q̇, 0)·h (the person's torque, sensed or estimated), summed over the joints. In
  ``passive`` the robot drives the reference whatever the person does: W_r is not separated from the
  tracking law's work, and the share is left empty (None);
- ``active_rom_deg``: per joint the range max − min of q the arm went through [deg];
- ``peak_interaction_nm``: per joint the largest |τ_int| [N·m];
- ``gain``, ``gain_after``: the assist-as-needed gain at the repetition's start and the one its end adapted
  it to [N·m/rad per joint] (``summary.json``'s ``interaction``; active_assisted only).

``write_interaction`` writes them as ``interaction.json`` and draws them (``interaction.png``).

``patient_trend(root, patient)`` reads every record of one patient under ``root`` (``exort report
--patient ID``), in start order, and gives per session and exercise the mean assistance share, the
largest active range of the moved joints and the peak interaction torque. Offline work.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from exort.records.catalog import record_folders
from exort.records.record import META
from exort.records.replay import RecordedSession, read_recorded_session
from exort.telemetry.ring import ACTIONS
from hal.errors import ConfigError

INTERACTION_JSON = "interaction.json"
INTERACTION_PNG = "interaction.png"


def repetition_rows(rec: RecordedSession) -> list[dict[str, Any]]:
    """One row per (exercise, repetition) of the record (see the module docstring)."""
    lay, rows = rec.layout, rec.rows
    if "tau_int" not in lay:
        return []
    col = lay.columns(rows)
    ex, rep = col["exercise"][:, 0], col["repetition"][:, 0]
    control = col["action"][:, 0] == ACTIONS.index("control")
    dt = float(np.median(np.diff(col["t"][:, 0]))) if len(rows) > 1 else 0.0
    exercises = rec.summary.get("exercises", [])
    gains = rec.summary.get("interaction", [])
    names = lay.joint_names
    out: list[dict[str, Any]] = []
    for e, r in sorted({(int(a), int(b)) for a, b in zip(ex, rep, strict=True) if b >= 0}):
        m = (ex == e) & (rep == r) & control
        if not m.any():
            continue
        info = exercises[e] if e < len(exercises) and isinstance(exercises[e], dict) else {}
        mode = str(info.get("mode", "passive"))
        dq, tau_int = col["dq"][m], col["tau_int"][m]
        tau_mode = col["tau_mode"][m] if "tau_mode" in col else np.full_like(dq, np.nan)
        w_p = float(np.maximum(np.nan_to_num(tau_int) * dq, 0.0).sum() * dt)
        w_r = float(np.maximum(np.nan_to_num(tau_mode) * dq, 0.0).sum() * dt)
        share = None if mode == "passive" or w_r + w_p <= 0 else 100.0 * w_r / (w_r + w_p)
        q = col["q"][m]
        curve = gains[e].get("gains", []) if e < len(gains) and isinstance(gains[e], dict) else []
        out.append({
            "exercise": e, "name": info.get("name", ""), "repetition": r, "mode": mode,
            "assistance_pct": share, "patient_work_j": w_p, "robot_work_j": w_r,
            "active_rom_deg": dict(zip(names, np.degrees(q.max(axis=0) - q.min(axis=0)).tolist(), strict=True)),
            "peak_interaction_nm": dict(zip(names, np.nanmax(np.abs(tau_int), axis=0).tolist(), strict=True)),
            "gain": dict(zip(names, curve[r], strict=True)) if r < len(curve) else None,
            "gain_after": dict(zip(names, curve[r + 1], strict=True)) if r + 1 < len(curve) else None,
        })
    return out


def format_rows(rows: list[dict[str, Any]]) -> str:
    """The per-repetition table as text (the joint with the largest active range per row)."""
    lines = [f"{'ex':>3s} {'rep':>4s} {'mode':16s} {'assist %':>9s} {'joint':20s} {'ROM °':>7s} "
             f"{'peak τ_int N·m':>15s} {'gain N·m/rad':>13s}"]
    for row in rows:
        rom = row["active_rom_deg"]
        j = max(rom, key=rom.get)
        share = "—" if row["assistance_pct"] is None else f"{row['assistance_pct']:.1f}"
        gain = "—" if row["gain"] is None else f"{row['gain'][j]:.1f}"
        lines.append(f"{row['exercise']:3d} {row['repetition']:4d} {row['mode']:16s} {share:>9s} {j:20s} "
                     f"{rom[j]:7.1f} {max(row['peak_interaction_nm'].values()):15.2f} {gain:>13s}")
    return "\n".join(lines)


def write_interaction(folder: str | Path) -> tuple[Path, str]:
    """``interaction.json`` and its figure ``interaction.png`` in the record ``folder``; returns the JSON's
    path and the text table."""
    rec = read_recorded_session(folder)
    rows = repetition_rows(rec)
    path = rec.folder / INTERACTION_JSON
    path.write_text(json.dumps(rows, indent=1))
    if rows:
        render_interaction(rows, rec.folder / INTERACTION_PNG)
    return path, format_rows(rows)


def render_interaction(rows: list[dict[str, Any]], path: Path) -> Path:
    """The figure of ``draw_interaction``, one panel under the other, to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    draw_interaction(list(axes), rows)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def draw_interaction(axes: list[Any], rows: list[dict[str, Any]]) -> None:
    """Into three matplotlib axes, per repetition (x: the session's repetitions in order, one colour per
    exercise, labelled for a legend): the assistance share [%], the peak interaction torque [N·m] and the
    assist-as-needed gain of the moved joint at each repetition's start, then (half a step on) after its last."""
    from matplotlib.ticker import MaxNLocator

    x = np.arange(len(rows))
    for e in sorted({r["exercise"] for r in rows}):
        idx = [i for i, r in enumerate(rows) if r["exercise"] == e]
        label = f"{rows[idx[0]]['name']} ({rows[idx[0]]['mode'].replace('_', ' ')})"
        rom = rows[idx[0]]["active_rom_deg"]
        joint = max(rom, key=rom.get)
        share = [np.nan if rows[i]["assistance_pct"] is None else rows[i]["assistance_pct"] for i in idx]
        gain = [np.nan if rows[i]["gain"] is None else rows[i]["gain"][joint] for i in idx]
        after = rows[idx[-1]]["gain_after"]
        axes[0].plot(x[idx], share, "o-", label=label)
        axes[1].plot(x[idx], [max(rows[i]["peak_interaction_nm"].values()) for i in idx], "o-")
        axes[2].plot([*x[idx], *([x[idx[-1]] + 0.5] if after is not None else [])],
                     [*gain, *([after[joint]] if after is not None else [])], "o-")
    for ax, title in zip(axes, ("assistance share [%]", "peak interaction torque [N·m]",
                                "assist-as-needed gain, moved joint [N·m/rad]"), strict=True):
        ax.set_title(title, fontsize=9)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.grid(alpha=0.3)
        ax.set_xlabel("repetition (session order)", fontsize=8)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def patient_trend(root: str | Path, patient: str) -> list[dict[str, Any]]:
    """Per session of ``patient`` under ``root`` (in start order) and exercise: the mean assistance share,
    the largest active range [deg] and the peak interaction torque [N·m] over its repetitions.

    Raises:
        ConfigError: no record of that patient under ``root``.
    """
    found = []
    for folder in record_folders(Path(root)):
        meta = json.loads((folder / META).read_text())
        if Path(str(meta.get("patient", ""))).stem == patient:
            found.append((str(meta.get("started", "")), folder))
    if not found:
        raise ConfigError(f"no session record of patient {patient!r} under {root}")
    trend: list[dict[str, Any]] = []
    for started, folder in sorted(found):
        rows = repetition_rows(read_recorded_session(folder))
        for e in sorted({r["exercise"] for r in rows}):
            mine = [r for r in rows if r["exercise"] == e]
            shares = [r["assistance_pct"] for r in mine if r["assistance_pct"] is not None]
            trend.append({
                "started": started, "folder": str(folder), "exercise": mine[0]["name"], "mode": mine[0]["mode"],
                "repetitions": len(mine), "assistance_pct": float(np.mean(shares)) if shares else None,
                "active_rom_deg": max(max(r["active_rom_deg"].values()) for r in mine),
                "peak_interaction_nm": max(max(r["peak_interaction_nm"].values()) for r in mine),
            })
    return trend


def format_trend(trend: list[dict[str, Any]]) -> str:
    lines = [f"{'started':26s} {'exercise':28s} {'mode':16s} {'reps':>5s} {'assist %':>9s} {'ROM °':>7s} "
             f"{'peak τ_int N·m':>15s}"]
    for t in trend:
        share = "—" if t["assistance_pct"] is None else f"{t['assistance_pct']:.1f}"
        lines.append(f"{t['started'][:26]:26s} {t['exercise'][:28]:28s} {t['mode']:16s} {t['repetitions']:5d} "
                     f"{share:>9s} {t['active_rom_deg']:7.1f} {t['peak_interaction_nm']:15.2f}")
    return "\n".join(lines)
