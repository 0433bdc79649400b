"""The clinician's one-page session report (``exort report SESSION_DIR``): PNG or PDF, with matplotlib.

Per exercise, from the per-cycle record (``exort.records.replay.read_recorded_session``):

- range of motion per joint: the range the exercise asked for (min..max of q_d) against the range the
  arm achieved (min..max of q), in degrees; joints the exercise holds still are listed, not drawn.
  Statistics cover the repetitions (``repetition`` ≥ 0) under control: not the move to the exercise's
  start, nor stops and holds (whose reference is the stop law's);
- repetitions done (and planned, when the summary lists the session's exercises): those the session's
  reference went past (to the next repetition or exercise, or the end of a completed session), so a
  repetition cut by a stop or by the end of a killed record is shown as interrupted, and one paused and
  resumed is done;
- tracking error: RMS of e = q − q_d over the cycles under control, in degrees;
- effort: RMS of the commanded joint torque, in N·m;
- every stop (run state entering PAUSED, STOPPING, SAFE_OFF, ESTOP or FAULT) with its cause, taken from
  the safety event log when there is one; the normal end of a completed session is not a stop;
- with an interactive mode in the session: per repetition the assistance share, the peak interaction
  torque and the assist-as-needed gain (``exort.records.interaction_report``), in a band along the foot.

The page opens with who and what it is: the patient, the session, its date, the record's folder (the
session's identity) and how it ended. Its labels are the clinician's words (``exort.labels``: joint names,
run states), not the runtime's identifiers; the controller, cycle count and overruns stand in the footer.
Angles in the report are degrees (clinical convention); everything else is SI.
"""

from __future__ import annotations

import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from exort.labels import joint_title, state_words
from exort.progress import progress
from exort.records.interaction_report import draw_interaction, repetition_rows
from exort.records.replay import RecordedSession, read_recorded_session
from exort.telemetry.rerun_writer import state_name
from exort.telemetry.ring import ACTIONS, run_state_code
from hal.errors import ConfigError

PAGE_PX = (1754, 1240)  # A4 landscape (297 × 210 mm) at DPI [pixels]
DPI = 150
STOP_STATES = ("PAUSED", "STOPPING", "SAFE_OFF", "ESTOP", "FAULT")
MOVED_DEG = 2.0  # a joint whose target range is below this is "held" in that exercise [deg]
CAUSE_WINDOW_S = 0.5  # a warning or fault this long before a stop is its cause [s]
REPORT_PNG = "report.png"


@dataclass
class JointStats:
    """One joint in one exercise: ranges [deg], RMS tracking error [deg], RMS torque [N·m]."""

    name: str
    target: tuple[float, float]
    achieved: tuple[float, float]
    rms_error_deg: float
    torque_rms: float

    @property
    def moved(self) -> bool:
        return self.target[1] - self.target[0] >= MOVED_DEG

    @property
    def coverage(self) -> float:
        """Achieved range / target range (1 = the full range was reached)."""
        span = self.target[1] - self.target[0]
        return (self.achieved[1] - self.achieved[0]) / span if span > 0 else float("nan")


@dataclass
class Stop:
    """A stop: when [s], the state entered, in which exercise and repetition (-1: before the first one /
    moving to the exercise's start), and why."""

    t: float
    state: str
    exercise: int
    repetition: int
    cause: str

    @property
    def where(self) -> str:
        if self.exercise < 0:
            return "approach to the first posture"
        if self.repetition < 0:
            return f"moving to the start of exercise {self.exercise + 1}"
        return f"exercise {self.exercise + 1}, repetition {self.repetition + 1}"

    @property
    def line(self) -> str:
        """``"at 0:12: emergency stop (exercise 1, repetition 2)"``."""
        minutes, seconds = divmod(int(self.t), 60)
        return f"at {minutes}:{seconds:02d}: {state_words(self.state)} ({self.where})"


@dataclass
class ExerciseStats:
    """One exercise of the session."""

    index: int
    name: str
    repetitions: int
    planned: int | None
    interrupted: bool
    duration_s: float
    joints: list[JointStats]
    stops: list[Stop] = field(default_factory=list)


@dataclass
class SessionReport:
    """Everything on the page."""

    title: str
    details: list[str]
    exercises: list[ExerciseStats]
    stops: list[Stop]
    footer: str
    interaction: list[dict[str, Any]] = field(default_factory=list)  # repetition rows, interactive sessions


def _planned(summary: dict[str, Any], index: int) -> int | None:
    exercises = summary.get("exercises", [])
    if index < len(exercises) and isinstance(exercises[index], dict):
        reps = exercises[index].get("repetitions")
        return int(reps) if isinstance(reps, int | float) else None
    return None


def _stops(rec: RecordedSession) -> list[Stop]:
    """Run-state changes into a stop state, except the normal end of a completed session (a stop after
    which the session never ran again). The cause is the latest warning/fault of the event log in the
    ``CAUSE_WINDOW_S`` before the stop, else the event log's record of the stop itself."""
    lay, rows = rec.layout, rec.rows
    if "run_state" not in lay or rows.shape[0] == 0:
        return []
    codes = lay.view(rows, "run_state")[:, 0]
    cycles = lay.view(rows, "cycle")[:, 0]
    t = lay.view(rows, "t")[:, 0]
    ex = lay.view(rows, "exercise")[:, 0] if "exercise" in lay else np.full(len(t), -1.0)
    rep = lay.view(rows, "repetition")[:, 0] if "repetition" in lay else np.full(len(t), -1.0)
    running = np.flatnonzero(codes == run_state_code("RUNNING"))
    last_running = cycles[running[-1]] if running.size else -np.inf
    completed = rec.summary.get("outcome") == "completed"
    per_cycle = (cycles[-1] - cycles[0]) / (t[-1] - t[0]) if t[-1] > t[0] else 1.0
    window = CAUSE_WINDOW_S * per_cycle
    change = np.flatnonzero(np.concatenate(([False], codes[1:] != codes[:-1])))
    out = []
    for i in change:
        state, c = state_name(codes[i]), cycles[i]
        if state not in STOP_STATES or (completed and c > last_running):
            continue
        warned = [e for e in rec.events if e.level in ("WARN", "ERROR", "CRITICAL") and c - window <= e.cycle <= c]
        same = [e for e in rec.events if e.cycle == c]
        cause = warned[-1].text if warned else same[-1].text if same else "no cause recorded"
        out.append(Stop(float(t[i]), state, int(ex[i]), int(rep[i]), cause))
    return out


def _finished(ex: np.ndarray, rep: np.ndarray, completed: bool) -> set[tuple[int, int]]:
    """The (exercise, repetition) pairs the session's reference went past: every repetition (≥ 0) of a
    row followed by a row further on in the session (a later repetition, or a later exercise), and the
    last row's when the session ``completed`` (its reference finished there). This is the runtime's
    ``repetitions_done`` count (a repetition ends with its last step, and the next step is further on)."""
    if ex.size == 0:
        return set()
    forward = (ex[1:] > ex[:-1]) | ((ex[1:] == ex[:-1]) & (rep[1:] > rep[:-1]))
    left = np.flatnonzero(forward & (rep[:-1] >= 0))
    out = {(int(ex[i]), int(rep[i])) for i in left}
    if completed and rep[-1] >= 0:
        out.add((int(ex[-1]), int(rep[-1])))
    return out


def _joint_stats(rec: RecordedSession, sel: np.ndarray) -> list[JointStats]:
    lay, rows = rec.layout, rec.rows[sel]
    deg = np.degrees
    q, q_d = deg(lay.view(rows, "q")), deg(lay.view(rows, "q_d"))
    e = deg(lay.view(rows, "e")) if "e" in lay else q - q_d
    tau = lay.view(rows, "tau") if "tau" in lay else np.full_like(q, np.nan)
    out = []
    for j, name in enumerate(lay.joint_names):
        rms_e = float(np.sqrt(np.mean(e[:, j] ** 2))) if e.shape[0] else float("nan")
        out.append(JointStats(name, (float(q_d[:, j].min()), float(q_d[:, j].max())),
                              (float(q[:, j].min()), float(q[:, j].max())), rms_e,
                              float(np.sqrt(np.mean(tau[:, j] ** 2)))))
    return out


def build_report(rec: RecordedSession) -> SessionReport:
    """The report's content from a loaded session.

    Raises:
        ConfigError: the record has no rows or lacks the channels the report needs.
    """
    lay, rows = rec.layout, rec.rows
    for name in ("t", "q", "q_d"):
        if name not in lay:
            raise ConfigError(f"the session record has no {name!r} column; cannot report", file=str(rec.table))
    if rows.shape[0] == 0:
        raise ConfigError("the session record has no cycles", file=str(rec.table))
    t = lay.view(rows, "t")[:, 0]
    ex = lay.view(rows, "exercise")[:, 0] if "exercise" in lay else np.zeros(len(t))
    rep = lay.view(rows, "repetition")[:, 0] if "repetition" in lay else np.zeros(len(t))
    stops = _stops(rec)
    names = rec.exercise_names
    # the session's reference is in force only under control (a stop's reference is the stop law's)
    control = (lay.view(rows, "action")[:, 0] == ACTIONS.index("control")) if "action" in lay else np.full(len(t), True)
    finished = _finished(ex, rep, rec.summary.get("outcome") == "completed")
    exercises = []
    for k in sorted(int(v) for v in np.unique(ex) if v >= 0):
        sel = (ex == k) & (rep >= 0) & control  # repetition -1 is the move to the exercise's start posture
        if not sel.any():
            continue
        ts = t[sel]
        done = {r for e, r in finished if e == k}
        started = {int(r) for r in np.unique(rep[(ex == k) & (rep >= 0)])}
        exercises.append(ExerciseStats(
            index=k,
            name=names[k] if k < len(names) else f"exercise {k + 1}",
            repetitions=len(done),
            planned=_planned(rec.summary, k),
            interrupted=bool(started - done),
            duration_s=float(ts[-1] - ts[0]) if ts.size > 1 else 0.0,
            joints=_joint_stats(rec, sel),
            stops=[s for s in stops if s.exercise == k],
        ))
    title, details = _identity(rec, float(t[-1] - t[0]), len(exercises), len(stops))
    per_rep = repetition_rows(rec)
    interactive = per_rep if any(r["mode"] != "passive" for r in per_rep) else []
    return SessionReport(title, details, exercises, stops, _technical_footer(rec), interactive)


def _identity(rec: RecordedSession, duration_s: float, exercises: int, stops: int) -> tuple[str, list[str]]:
    """The page's title (patient and session) and the lines under it: when, how long, how it ended, and the
    record's folder, which names this one session."""
    s = rec.summary
    patient = Path(str(s.get("patient") or "")).stem or "not recorded"
    session = str(s.get("session") or s.get("session_name") or rec.folder.name)
    title = f"Patient: {patient}   ·   Session: {joint_title(session)}"
    minutes, seconds = divmod(round(duration_s), 60)
    details = [_started(str(s.get("started", ""))), f"{minutes} min {seconds:02d} s",
               f"{exercises} exercise(s)", "no stops" if stops == 0 else f"{stops} stop(s)", _outcome(s),
               f"record {rec.folder.name}"]
    return title, [d for d in details if d]


def _started(stamp: str) -> str:
    """``20261224-023655`` (the record's start) as ``24 Dec 2026, 02:36``; anything else as it is."""
    try:
        return time.strftime("%d %b %Y, %H:%M", time.strptime(stamp, "%Y%m%d-%H%M%S"))
    except ValueError:
        return stamp


def _outcome(summary: dict[str, Any]) -> str:
    outcome = summary.get("outcome")
    if outcome is None:
        return "ended without a summary (the program was stopped or crashed)"
    if outcome == "completed":
        return "completed as planned"
    return f"ended early ({str(outcome).lower()})"


def _technical_footer(rec: RecordedSession) -> str:
    """For the engineer: controller, cycles, overruns and the record's path."""
    s, lay, rows = rec.summary, rec.layout, rec.rows
    sched = s.get("scheduler", {}) if isinstance(s.get("scheduler"), dict) else {}
    bits = [f"controller {s['controller']}"] if s.get("controller") else []
    bits.append(f"{rows.shape[0]} cycles")
    if "overruns" in sched:
        bits.append(f"{sched['overruns']} overruns")
    if "overruns" in lay and "overruns" not in sched:
        bits.append(f"{int(lay.view(rows, 'overruns')[-1, 0])} overruns")
    bits.append(f"record: {rec.folder}")
    return "technical: " + " · ".join(bits)


#: the two bar charts: the statistic and its title, in the clinician's words
ERROR_TITLE = "Distance from the planned movement (average, degrees)"
EFFORT_TITLE = "Motor effort (average joint torque, N·m)"


def render(report: SessionReport, path: str | Path) -> Path:
    """Draw the one-page report to ``path`` (.png or .pdf). Returns the path."""
    import matplotlib.pyplot as plt

    path = Path(path)
    if path.suffix.lower() not in (".png", ".pdf"):
        raise ConfigError(f"{path}: the report is written as .png or .pdf")
    fig = draw(report)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def draw(report: SessionReport) -> Any:
    """The one-page report as a matplotlib figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.gridspec import GridSpec

    n_ex = max(1, len(report.exercises))
    fig = plt.figure(figsize=(PAGE_PX[0] / DPI, PAGE_PX[1] / DPI), dpi=DPI)
    fig.text(0.02, 0.975, report.title, fontsize=15, weight="bold", va="top")
    fig.text(0.02, 0.945, "   ·   ".join(report.details), fontsize=8.5, va="top", color="0.25")
    fig.text(0.02, 0.012, report.footer, fontsize=7, color="0.45")
    bottom = 0.37 if report.interaction else 0.08  # the interaction band below the rest
    gs = GridSpec(n_ex, 1, figure=fig, left=0.14, right=0.57, top=0.865, bottom=bottom, hspace=0.75)
    rom = [fig.add_subplot(gs[row, 0]) for row in range(len(report.exercises))]
    for rom_ax, ex in zip(rom, report.exercises, strict=True):
        _rom_axes(rom_ax, ex)
    keyed = [a for a in rom if a.get_legend_handles_labels()[0]]
    if keyed:  # one key for every exercise's bars, above them
        fig.legend(*keyed[0].get_legend_handles_labels(), loc="upper left", bbox_to_anchor=(0.135, 0.92), fontsize=7,
                   frameon=False, ncols=2)
    right = GridSpec(3, 1, figure=fig, left=0.64, right=0.97, top=0.87, bottom=bottom, hspace=0.6,
                     height_ratios=[1, 1, 0.9])
    ax = fig.add_subplot(right[0])
    _bars(ax, report.exercises, "rms_error_deg", ERROR_TITLE)
    if report.exercises:
        fig.legend(*ax.get_legend_handles_labels(), loc="upper left", bbox_to_anchor=(0.635, 0.92), fontsize=7,
                   frameon=False, ncols=min(5, len(report.exercises)))
    ax2 = fig.add_subplot(right[1])
    _bars(ax2, report.exercises, "torque_rms", EFFORT_TITLE)
    _stops_axes(fig.add_subplot(right[2]), report.stops)
    if report.interaction:
        band = GridSpec(1, 3, figure=fig, left=0.07, right=0.97, top=0.22, bottom=0.07, wspace=0.3)
        axes = [fig.add_subplot(band[0, k]) for k in range(3)]
        draw_interaction(axes, report.interaction)
        fig.legend(*axes[0].get_legend_handles_labels(), loc="lower left", bbox_to_anchor=(0.065, 0.245),
                   fontsize=7, frameon=False, ncols=4)
    if not report.exercises:
        fig.text(0.3, 0.5, "no exercise was reached in this session", ha="center", fontsize=12)
        for empty in (ax, ax2):
            empty.axis("off")
    return fig


def _rom_axes(ax: Any, ex: ExerciseStats) -> None:
    moved = [j for j in ex.joints if j.moved]
    held = [joint_title(j.name) for j in ex.joints if not j.moved]
    reps = f"{ex.repetitions}/{ex.planned}" if ex.planned is not None else f"{ex.repetitions}"
    if ex.interrupted:
        reps += " (+1 interrupted)"
    stops = f" · {len(ex.stops)} stop(s)" if ex.stops else ""
    ax.set_title(f"{ex.index + 1}. {ex.name}: {reps} repetitions, {ex.duration_s:.0f} s{stops}",
                 fontsize=8.5, loc="left", weight="bold")
    ys = np.arange(len(moved))
    for y, j in zip(ys, moved, strict=True):
        ax.barh(y, j.target[1] - j.target[0], left=j.target[0], height=0.7, color="none", edgecolor="tab:orange",
                linewidth=1.4, hatch="///", label="planned range" if y == 0 else None)
        ax.barh(y, j.achieved[1] - j.achieved[0], left=j.achieved[0], height=0.38, color="tab:blue",
                label="range reached" if y == 0 else None)
        ax.text(max(j.target[1], j.achieved[1]) + 2, y,
                f"reached {_deg(j.achieved[0])} to {_deg(j.achieved[1])}° of {_deg(j.target[0])} to "
                f"{_deg(j.target[1])}° ({100 * j.coverage:.0f} %)", va="center", fontsize=7)
    ax.set_yticks(ys, [joint_title(j.name) for j in moved], fontsize=8)
    ax.set_ylim(max(len(moved), 2) - 0.5, -0.5)  # same bar thickness whatever the number of joints
    ax.tick_params(axis="x", labelsize=7)
    label = "joint angle [°]"
    if held:
        label += "      not moved in this exercise: " + ", ".join(held)
    ax.set_xlabel(label, fontsize=7)
    lo = min([min(j.target[0], j.achieved[0]) for j in moved], default=0.0)
    hi = max([max(j.target[1], j.achieved[1]) for j in moved], default=10.0)
    ax.set_xlim(lo - 5, hi + 0.6 * (hi - lo) + 10)
    ax.grid(axis="x", alpha=0.3)


def _deg(x: float) -> str:
    """An angle to the degree, without a "-0"."""
    return f"{x:.0f}" if round(x) != 0 else "0"


def _bars(ax: Any, exercises: list[ExerciseStats], attr: str, title: str) -> None:
    ax.set_title(title, fontsize=9, loc="left", weight="bold")
    if not exercises:
        return
    names = [j.name for j in exercises[0].joints]
    width = 0.8 / len(exercises)
    x = np.arange(len(names))
    for k, ex in enumerate(exercises):
        values = [getattr(j, attr) for j in ex.joints]
        ax.bar(x + (k - (len(exercises) - 1) / 2) * width, values, width, label=f"exercise {ex.index + 1}")
    ax.set_xticks(x, [joint_title(n).replace(" ", "\n", 1) for n in names], fontsize=6.5)
    ax.tick_params(axis="y", labelsize=7)
    ax.grid(axis="y", alpha=0.3)


def _stops_axes(ax: Any, stops: list[Stop]) -> None:
    ax.set_title("Stops and why", fontsize=9, loc="left", weight="bold")
    ax.axis("off")
    if not stops:
        ax.text(0.0, 0.85, "No stops: the session ran without interruption.", fontsize=8, transform=ax.transAxes)
        return
    lines = []
    for s in stops[:5]:
        lines.append(s.line)
        lines += textwrap.wrap(s.cause, 62, initial_indent="    ", subsequent_indent="    ", max_lines=3)
    if len(stops) > 5:
        lines.append(f"... and {len(stops) - 5} more (see the event log)")
    ax.text(0.0, 1.0, "\n".join(lines), fontsize=7, family="monospace", va="top", transform=ax.transAxes)


def write_report(folder: str | Path, out: str | Path | None = None) -> Path:
    """Load the session in ``folder``, build and render its report (default ``<folder>/report.png``), with a
    progress bar over the three steps."""
    with progress(3, f"report {Path(folder).name}", unit=" steps") as bar:
        bar.note("reading the record")
        rec = read_recorded_session(folder)
        bar.update_to(1)
        bar.note("statistics")
        report = build_report(rec)
        bar.update_to(2)
        bar.note("drawing")
        path = render(report, Path(out) if out is not None else rec.folder / REPORT_PNG)
        bar.update_to(3)
    return path
