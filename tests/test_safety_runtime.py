"""The supervisor in the real loop (``exort run``'s assembly, lockstep): pause and resume continue the
session smoothly, a stop request (Ctrl-C / SIGTERM) is a category-2 stop and then a clean exit."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from exort.assembly.build import assemble
from safety.reactions import Cause, Reaction
from safety.state import RunState
from safety.verdict import Action

PERIOD = 0.001


def test_pause_and_resume_continue_the_session() -> None:
    run = assemble(fast=True)
    loop, sup = run.loop, run.supervisor
    loop.joints.activate()
    loop.run(max_cycles=1500)  # arm, start, move towards the first posture
    assert sup.state is RunState.RUNNING
    sup.request("pause", "test")
    q_d, e = [], []
    for _ in range(600):
        loop.step()
    assert sup.state is RunState.PAUSED and np.abs(loop.state.dq).max() < 0.02  # decelerated and held
    sup.request("resume", "test")
    for _ in range(4000):
        loop.step()
        q_d.append(loop.ref.q.copy())
        e.append(loop.state.q - loop.ref.q)
    assert sup.state is RunState.RUNNING, [r.message(sup.limits.names) for r in sup.log.records[-3:]]
    assert not [r for r in sup.log.records if r.kind == "fault"]
    steps = np.abs(np.diff(np.array(q_d), axis=0)).max()
    assert steps < sup.limits.velocity_max.max() * PERIOD  # the reference is continuous across the resume
    assert np.abs(np.array(e)).max() < 0.5 * 0.2  # tracked well inside the tracking-error bound
    loop.joints.shutdown()


def test_stop_request_is_a_category2_stop_then_exit() -> None:
    run = assemble(fast=True, hold_s=0.2)
    loop, sup = run.loop, run.supervisor
    asked = []

    def ctrl_c(lp: object) -> None:
        if loop.cycle >= 2500 and not asked:
            asked.append(loop.cycle)
            loop.request_stop("operator stop (test)")

    outcome = loop.run(on_cycle=ctrl_c, every=1)
    loop.joints.shutdown()
    assert outcome == "stopped: operator stop (test)"
    events = [(r.event, r.after) for r in sup.log.records if r.kind == "transition"]
    assert ("stop", "STOPPING") in events and ("stopped", "HOLD") in events and events[-1] == ("disable", "SAFE_OFF")
    stop_cycle = next(r.cycle for r in sup.log.records if r.event == "stopped")
    assert (stop_cycle - asked[0]) * PERIOD <= 0.3 + 0.01  # at rest within the stop time


def _sigterm_run(tmp_path: Path, rerun: list[str], *, group: bool) -> dict[str, Any]:
    """Start ``exort run --fast`` in its own session, SIGTERM it (only it, or its whole process group as
    systemd's stop and `timeout` do) once it runs, and return its summary after checking the clean exit."""
    summary = tmp_path / "s.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "exort", "run", "--fast", "--quiet", "--rerun", *rerun, "--hold", "0.2",
         "--json", str(summary), "--out", str(tmp_path / "rec")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    deadline = time.monotonic() + 60
    while not (tmp_path / "rec" / "events.jsonl").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)
    if group:
        os.killpg(proc.pid, signal.SIGTERM)
    else:
        proc.send_signal(signal.SIGTERM)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    s: dict[str, Any] = json.loads(summary.read_text())
    assert s["outcome"] == "stopped: operator stop (SIGTERM)"
    assert s["safety"]["final_state"] == "SAFE_OFF", s["safety"]
    kinds = [(e["event"], e["after"]) for e in s["safety"]["events"] if e["kind"] == "transition"]
    assert ("stop", "STOPPING") in kinds and ("stopped", "HOLD") in kinds
    assert not [e for e in s["safety"]["events"] if e["kind"] == "fault"]
    return s


def test_sigterm_stops_and_exits_cleanly(tmp_path: Path) -> None:
    _sigterm_run(tmp_path, ["off"], group=False)


def test_sigterm_to_the_process_group_spares_the_telemetry_writer(tmp_path: Path) -> None:
    """The Rerun writer process is in the run's process group: a group SIGTERM must not kill it first (it
    would be a background-thread fault and a cut recording); the run stops, then closes it."""
    s = _sigterm_run(tmp_path, ["save", str(tmp_path / "t.rrd")], group=True)
    rerun = s["telemetry"]["rerun"]
    assert "error" not in rerun and rerun["dropped"] == 0, rerun
    assert rerun["rows"] == s["telemetry_rows"]  # every row the loop pushed reached the recording


def test_a_watched_worker_failure_changes_the_command_of_the_next_cycle() -> None:
    # a worker thread (the record writer) stores its exception between two cycles: the next cycle's check
    # is the first that can see it, and that cycle already writes the reaction (background_exception)
    class Worker:
        error: BaseException | None = None

    run = assemble(fast=True)
    loop, sup = run.loop, run.supervisor
    worker = Worker()
    loop.watch(worker)
    loop.run(max_cycles=1500)
    assert sup.state is RunState.RUNNING
    worker.error = OSError("disk full")
    at = loop.cycle
    verdict = loop.step()
    faults = [r for r in sup.log.records if r.kind == "fault"]
    assert faults and faults[0].cause == "background_exception" and faults[0].cycle == at, faults
    reaction = sup.reactions[Cause.BACKGROUND_EXCEPTION]
    assert verdict.run_state == RunState.FAULT and faults[0].reaction == reaction.value
    assert verdict.action is (Action.TORQUE_OFF if reaction is Reaction.STOP0 else Action.STOP)
    loop.joints.shutdown()


def test_a_resume_during_the_final_hold_is_stopped_again_and_the_run_ends_at_rest() -> None:
    """After a stop request the run holds ``hold_s`` before it ends. An operator's resume in that hold (key
    p, ``exort ctl resume``) is accepted by the supervisor (HOLD -> RUNNING), but the run is ending: the
    loop stops it again (category 2) in the cycle RUNNING is entered, the countdown starts over, and the run
    ends held at rest and disabled, never in RUNNING with the arm moving."""
    run = assemble(fast=True, hold_s=0.2)
    loop, sup = run.loop, run.supervisor
    asked: list[int] = []
    resumed: list[int] = []

    def operator(lp: object) -> None:
        if loop.cycle >= 2500 and not asked:
            asked.append(loop.cycle)
            loop.request_stop("operator stop (test)")
        if asked and not resumed and sup.state is RunState.HOLD:
            resumed.append(loop.cycle)
            sup.request("resume", "test")

    outcome = loop.run(on_cycle=operator, every=1)
    loop.joints.shutdown()
    assert outcome == "stopped: operator stop (test)"
    events = [(r.event, r.after, r.cycle) for r in sup.log.records if r.kind == "transition"]
    after = [(e, a) for e, a, c in events if c >= resumed[0]]
    assert after[:2] == [("resume", "RUNNING"), ("stop", "STOPPING")]
    resume_cycle = next(c for e, a, c in events if c >= resumed[0] and e == "resume")
    assert next(c for e, a, c in events if c >= resumed[0] and e == "stop") == resume_cycle
    assert after[-2:] == [("stopped", "HOLD"), ("disable", "SAFE_OFF")]
    stopped = next(c for e, a, c in events if c >= resumed[0] and e == "stopped")
    assert loop.cycle - stopped >= round(0.2 / PERIOD)  # the whole hold after the second stop
    assert np.abs(loop.state.dq).max() < 0.02  # at rest when the brakes engage


def test_the_stop_reference_is_the_stop_laws_pose_when_a_command_monitor_stops_the_run() -> None:
    """A controller that raises in a CONTROL cycle is reacted to inside ``limit`` (stop2), after the cycle's
    check: the recorded reference (q_d, and so e) of the stop that follows is the stop law's stop pose, not
    an older one (the arming pose). Once the deceleration is over the arm is held there: e is small."""
    run = assemble(fast=True)
    loop, sup = run.loop, run.supervisor
    loop.run(max_cycles=2500)  # well away from the arming pose
    assert sup.state is RunState.RUNNING
    arming_pose = loop._hold_ref.q.copy()

    def raising(*args: object) -> np.ndarray:
        raise RuntimeError("drill")

    loop.controller.update = raising  # type: ignore[method-assign]
    loop.step()
    assert sup.state is RunState.FAULT
    for _ in range(400):
        loop.step()
        np.testing.assert_array_equal(loop.ref.q, sup.stop_law.stop_pose)
    assert np.abs(loop.ref.q - arming_pose).max() > 0.1  # a different pose from the stop before
    assert np.abs(loop.state.q - loop.ref.q).max() < 0.02  # held at the recorded stop pose
    loop.joints.shutdown()


def test_a_resume_that_cannot_be_planned_is_stopped_and_held_not_a_crash() -> None:
    """Resuming re-plans the reference inside the cycle: if the catch-up is refused and the session cannot
    start over from where the arm is either (``reference.start`` raises ConfigError), the loop stops the
    resume again (category 2, the reason logged) and holds the arm; the loop never raises."""
    from hal.errors import ConfigError

    run = assemble(fast=True)
    loop, sup = run.loop, run.supervisor
    loop.joints.activate()
    loop.run(max_cycles=1500)
    sup.request("pause", "test")
    for _ in range(600):
        loop.step()
    assert sup.state is RunState.PAUSED

    def refuse(*args: object) -> bool:
        return False

    def cannot_start(*args: object) -> None:
        raise ConfigError("the move would leave the range of motion")

    loop._catchup.begin = refuse  # type: ignore[method-assign]
    loop.reference.start = cannot_start  # type: ignore[method-assign]
    sup.request("resume", "test")
    for _ in range(600):
        loop.step()
    events = [(r.event, r.after) for r in sup.log.records if r.kind == "transition"]
    assert events[-3:] == [("resume", "RUNNING"), ("stop", "STOPPING"), ("stopped", "HOLD")]
    stop = next(r for r in reversed(sup.log.records) if r.event == "stop")
    assert "cannot resume the session from here: " in stop.cause and "range of motion" in stop.cause
    assert sup.state is RunState.HOLD and np.abs(loop.state.dq).max() < 0.02
    assert not [r for r in sup.log.records if r.kind == "fault"]
    loop.joints.shutdown()
