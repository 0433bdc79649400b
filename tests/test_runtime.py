"""The control loop: DESIGN.md's call order, the stop / torque-off paths, local stop causes, bad values
as status, and the telemetry row of each cycle."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from drivers.sim_backend.build import make_plant
from drivers.sim_backend.driver import SimJointInterface
from exort.controllers import make_controller
from exort.controllers.base import Controller
from exort.loop.control_loop import ControlLoop
from exort.loop.scheduler import Scheduler, SchedulerConfig
from exort.loop.stop_laws import RuckigStopLaw
from exort.model import load_robot
from exort.paths import CONFIG_DIR
from exort.telemetry.ring import ACTIONS, WRITE_STATUSES, run_state_code
from exort.trajectory.patient import load_patient
from exort.trajectory.reference import Reference
from exort.trajectory.session import SessionReference, load_session
from hal.types import FloatArray, JointCommand, JointState, WriteStatus
from safety.pass_through import PassThroughSupervisor
from safety.verdict import Action, Verdict

ROBOT = load_robot()
PATIENT = load_patient("default", ROBOT)
DT = 1e-3
SESSION = {
    "name": "short", "units": "deg",
    "home": {"shoulder_flexion": 80, "elbow_flexion": 60},  # gravity loads the shoulder here
    "exercises": [{"name": "lift", "kind": "point_to_point", "repetitions": 2, "rest": 0.1,
                   "targets": [{"posture": {"shoulder_flexion": 100, "elbow_flexion": 90}, "hold": 0.1}]}],
}


class Log:
    def __init__(self) -> None:
        self.calls: list[str] = []


class LoggingJoints(SimJointInterface):
    log: Log

    def _read(self) -> JointState:
        self.log.calls.append("read")
        return super()._read()

    def _write(self, command: JointCommand) -> WriteStatus:
        self.log.calls.append("write")
        return super()._write(command)


class ScriptedSupervisor(PassThroughSupervisor):
    """PassThrough with an action per cycle from a script, logging its calls."""

    def __init__(self, log: Log, script: dict[int, Action] | None = None) -> None:
        super().__init__(ROBOT.torque_peak, RuckigStopLaw(ROBOT, DT))
        self.log = log
        self.script = script or {}
        self.action = Action.CONTROL

    def check(self, cycle: int, state: JointState, *, overrun: bool = False) -> Verdict:
        self.log.calls.append("check")
        verdict = super().check(cycle, state, overrun=overrun)  # its own stop (a request, a background fault)
        self.action = self.script.get(cycle, self.action)
        return verdict if self.action is Action.CONTROL else Verdict(self.action, "STOPPING")

    def limit(self, tau: FloatArray | None, q_ref: FloatArray | None = None) -> JointCommand:
        self.log.calls.append("limit" if tau is not None else "limit(None)")
        return super().limit(tau, q_ref)

    def controller_failed(self, exc: BaseException) -> None:
        self.log.calls.append(f"controller_failed({exc})")


class LoggingController(Controller):
    def __init__(self, log: Log, inner: Controller, nan_at: int | None = None, raise_at: int | None = None) -> None:
        self.log, self.inner, self.nan_at, self.raise_at = log, inner, nan_at, raise_at
        self.name = inner.name
        self.resets = 0
        self.updates = 0

    def reset(self, state: JointState, ref: Reference) -> None:
        self.resets += 1
        self.inner.reset(state, ref)

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        self.log.calls.append("update")
        self.updates += 1
        if self.updates == self.raise_at:
            raise ZeroDivisionError("boom")
        tau = self.inner.update(t, state, ref, dt)
        return np.full_like(tau, np.nan) if self.updates == self.nan_at else tau

    def diagnostics(self) -> dict[str, FloatArray]:
        return {"e": self.inner.diagnostics()["e"], "gain": np.array([float(self.updates)])}


class LoggingReference(SessionReference):
    log: Log

    def next(self, dt: float) -> Reference:
        self.log.calls.append("next")
        return super().next(dt)


def make_loop(tmp_path: Path, script: dict[int, Action] | None = None, nan_at: int | None = None,
              hold_s: float = 0.5, raise_at: int | None = None,
              supervisor: type[ScriptedSupervisor] | None = None) -> tuple[ControlLoop, Log, Any]:
    log = Log()
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SESSION))
    session = load_session(path, PATIENT)
    joints = LoggingJoints(make_plant(ROBOT), ROBOT.joint_names, period_s=DT, clock="lockstep", q0=session.home)
    joints.log = log
    joints.configure()
    ref = LoggingReference(session)
    ref.log = log
    ctl = LoggingController(log, make_controller("computed_torque", ROBOT), nan_at, raise_at)
    sup = (supervisor or ScriptedSupervisor)(log, script)
    loop = ControlLoop(joints, ctl, ref, sup, ROBOT, Scheduler(SchedulerConfig(1000.0, "lockstep")),
                       ring_capacity=20_000, hold_s=hold_s)
    return loop, log, ctl


def channel(loop: ControlLoop, rows: np.ndarray, name: str) -> np.ndarray:
    return loop.layout.view(rows, name)


def test_each_cycle_calls_in_the_design_order(tmp_path: Path) -> None:
    loop, log, _ = make_loop(tmp_path)
    log.calls.clear()
    loop.run(max_cycles=5)
    order = ["read", "check", "update", "limit", "write"]  # cycle 0 uses the start reference
    assert log.calls[:5] == order
    per_cycle = ["read", "check", "next", "update", "limit", "write"]
    assert log.calls[5:] == per_cycle * 4


def test_a_session_runs_to_completion_and_the_telemetry_row_is_the_cycle(tmp_path: Path) -> None:
    loop, _, _ = make_loop(tmp_path)
    reader = loop.ring.reader("t")
    assert loop.run() == "completed"
    rows, dropped = reader.drain()
    assert dropped == 0 and len(rows) == loop.cycle == loop.totals.cycles
    k = np.arange(len(rows))
    assert np.array_equal(channel(loop, rows, "cycle")[:, 0], k)
    np.testing.assert_allclose(channel(loop, rows, "t")[:, 0], k * DT, rtol=0, atol=1e-12)
    np.testing.assert_allclose(channel(loop, rows, "stamp")[:, 0], k * DT, atol=1e-9)  # state measured at t_k
    e = channel(loop, rows, "q") - channel(loop, rows, "q_d")
    assert np.array_equal(channel(loop, rows, "e"), e)
    assert np.array_equal(channel(loop, rows, "tau"), channel(loop, rows, "tau_ctrl").clip(-ROBOT.torque_peak,
                                                                                          ROBOT.torque_peak))
    assert np.all(channel(loop, rows, "action") == ACTIONS.index("control"))
    assert np.all(channel(loop, rows, "run_state") == run_state_code("RUNNING"))
    assert channel(loop, rows, "repetition")[-1, 0] == 1 and loop.reference.repetitions_done == 2  # type: ignore[attr-defined]
    assert np.array_equal(channel(loop, rows, "diag.gain")[:, 0], k + 1)  # diagnostics of the same cycle
    # computed torque on the nominal plant tracks the smoothed reference closely
    assert np.abs(e).max() < 0.01
    summary = loop.summary()
    assert summary["cycles"] == len(rows) and summary["rms_error_rad"]["elbow_flexion"] < 0.01


def test_a_requested_stop_holds_the_last_reference_with_gravity_compensation(tmp_path: Path) -> None:
    loop, log, ctl = make_loop(tmp_path, hold_s=2.0)
    reader = loop.ring.reader("t")

    def stop_at_700(lp: ControlLoop) -> None:  # mid-move: the lift starts at once
        if lp.cycle == 700:
            lp.request_stop("operator stop (test)")

    assert loop.run(on_cycle=stop_at_700, every=1).startswith("stopped")
    rows, _ = reader.drain()
    assert len(rows) == 700 + 2000
    assert ctl.updates == 700  # the controller is not called while stopped
    # the stop law's torque still goes through the limiter (the supervisor's own: limit(None))
    assert log.calls.count("limit") + log.calls.count("limit(None)") == 2700
    assert np.all(channel(loop, rows, "action")[700:] == ACTIONS.index("stop"))
    q_last = channel(loop, rows, "q_d")[699]  # the last control reference
    q_hold = loop.supervisor.stop_pose  # the stop law's: decelerated to rest from where the arm was
    assert np.all(channel(loop, rows, "q_d")[700:] == q_hold) and np.abs(q_hold - q_last).max() < 0.1
    assert np.all(channel(loop, rows, "dq_d")[700:] == 0.0)
    assert np.abs(channel(loop, rows, "dq_d")[699]).max() > 0.1  # it really was moving
    q, dq = channel(loop, rows, "q"), channel(loop, rows, "dq")
    settled = slice(1700, None)  # 1 s after the stop
    assert np.abs(q[settled] - q_hold).max() < 0.02  # held near the stop pose against gravity ...
    assert np.abs(dq[settled]).max() < 0.01  # ... and at rest: the arm is not dropped
    assert not loop.joints.plant.brakes.any()  # type: ignore[attr-defined]  # held by the motors
    g = np.array([ROBOT.gravity(qq) for qq in q[-5:]])
    assert np.abs(g[:, 0]).min() > 5.0  # gravity really loads the shoulder in this pose


def test_a_supervisor_stop_writes_the_supervisors_command(tmp_path: Path) -> None:
    loop, log, ctl = make_loop(tmp_path, script={50: Action.STOP})
    reader = loop.ring.reader("t")
    log.calls.clear()
    loop.run(max_cycles=100)
    rows, _ = reader.drain()
    assert ctl.updates == 50
    assert log.calls.count("limit(None)") == 50  # the supervisor's own stop law from cycle 50
    assert loop.joints.plant.brakes.all()  # type: ignore[attr-defined]  # PassThrough: limit(None) brakes
    assert np.all(channel(loop, rows, "action")[50:] == ACTIONS.index("stop"))


def test_leaving_stop_resets_the_controller(tmp_path: Path) -> None:
    loop, _, ctl = make_loop(tmp_path, script={100: Action.STOP, 300: Action.CONTROL})
    loop.run(max_cycles=400)
    assert ctl.resets == 2  # once at construction, once on the way back to CONTROL
    assert ctl.updates == 100 + 100


def test_torque_off_writes_the_brake_command(tmp_path: Path) -> None:
    loop, _, _ = make_loop(tmp_path, script={50: Action.TORQUE_OFF})
    reader = loop.ring.reader("t")
    loop.run(max_cycles=100)
    rows, _ = reader.drain()
    assert loop.joints.plant.brakes.all()  # type: ignore[attr-defined]
    assert np.all(channel(loop, rows, "tau")[50:] == 0.0)
    assert np.all(channel(loop, rows, "action")[50:] == ACTIONS.index("torque_off"))
    assert np.all(channel(loop, rows, "dq")[52:] == 0.0)  # locked joints


class RawSupervisor(ScriptedSupervisor):
    """A (bad) supervisor that passes a NaN torque through: the joint interface must still refuse it."""

    def limit(self, tau: FloatArray | None, q_ref: FloatArray | None = None) -> JointCommand:
        return JointCommand(np.zeros(ROBOT.n) if tau is None else tau)


def test_a_nan_torque_is_a_status_not_an_exception(tmp_path: Path) -> None:
    loop, _, _ = make_loop(tmp_path, nan_at=30)
    reader = loop.ring.reader("t")
    loop.run(max_cycles=40)
    rows, _ = reader.drain()
    assert np.all(channel(loop, rows, "tau")[29] == 0.0)  # PassThrough: NaN -> torque off
    assert np.isnan(channel(loop, rows, "tau_ctrl")[29]).all()  # what the controller gave is recorded
    loop, _, _ = make_loop(tmp_path, nan_at=30, supervisor=RawSupervisor)
    reader = loop.ring.reader("t")
    loop.run(max_cycles=40)
    status = channel(loop, reader.drain()[0], "write_status")[:, 0]
    assert status[29] == WRITE_STATUSES.index("rejected_nonfinite")
    assert np.all(np.delete(status, 29) == WRITE_STATUSES.index("ok"))


def test_a_raising_controller_is_reported_and_never_crashes_the_loop(tmp_path: Path) -> None:
    loop, log, _ = make_loop(tmp_path, raise_at=20)
    log.calls.clear()
    loop.run(max_cycles=30)
    assert loop.cycle == 30
    i = log.calls.index("controller_failed(boom)")
    assert log.calls[i - 1] == "update" and log.calls[i + 1] == "limit(None)" and log.calls[i + 2] == "write"


def test_request_stop_holds_for_hold_s_then_ends(tmp_path: Path) -> None:
    loop, _, _ = make_loop(tmp_path, hold_s=0.25)

    def stop_at_200(lp: ControlLoop) -> None:
        if lp.cycle == 200:
            lp.request_stop("operator stop (test)")

    assert loop.run(on_cycle=stop_at_200, every=1) == "stopped: operator stop (test)"
    assert loop.cycle == 200 + 250


class FailingWorker:
    error: BaseException | None = None


def test_a_stored_background_exception_stops_the_run(tmp_path: Path) -> None:
    loop, _, _ = make_loop(tmp_path, hold_s=0.1)
    worker = FailingWorker()
    loop.watch(worker)

    def fail_at_50(lp: ControlLoop) -> None:
        if lp.cycle == 50:
            worker.error = OSError("disk full")

    outcome = loop.run(on_cycle=fail_at_50, every=1)
    assert outcome.startswith("stopped: background worker failed: OSError('disk full')")
    assert loop.cycle == 50 + 100


def test_the_loop_needs_configured_joints(tmp_path: Path) -> None:
    joints = SimJointInterface(make_plant(ROBOT), ROBOT.joint_names, period_s=DT)
    with pytest.raises(ValueError, match="joints must be configured"):
        ControlLoop(joints, make_controller("pd_gravity", ROBOT), SessionReference(load_session(
            "elbow_forearm", PATIENT)), PassThroughSupervisor(ROBOT.torque_peak), ROBOT,
            Scheduler(SchedulerConfig(1000.0, "lockstep")))


def test_exort_run_refuses_bad_sessions_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from exort.cli import main

    bad = tmp_path / "bad.yaml"
    data = yaml.safe_load((CONFIG_DIR / "sessions" / "shoulder_flexion.yaml").read_text())
    data["exercises"][1]["targets"][0]["posture"]["shoulder_flexion"] = 150
    bad.write_text(yaml.safe_dump(data))
    assert main(["run", "--fast", "--session", str(bad), "--out", str(tmp_path / "rec")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("exort run: error: ")
    assert "shoulder_flexion: 150 deg is outside the patient's range of motion" in err
    assert main(["run", "--backend", "can_motor"]) == 2
    assert "--backend can_motor needs --deploy CONFIG" in capsys.readouterr().err
    paced = tmp_path / "paced_can.yaml"  # a CAN config may not pace its (real) drives like a simulator
    can = yaml.safe_load((CONFIG_DIR / "deploy" / "exo5_virtual.yaml").read_text())
    can["scheduler"]["policy"] = "paced"
    paced.write_text(yaml.safe_dump(can))
    assert main(["run", "--backend", "can_motor", "--deploy", str(paced), "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert f"{paced}: scheduler.policy: paced paces a simulated plant" in err and "policy: realtime" in err



def test_exort_run_fast_writes_the_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from exort.cli import main

    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SESSION))
    out, js = tmp_path / "rec", tmp_path / "s.json"
    assert main(["run", "--fast", "--quiet", "--session", str(path), "--controller", "computed_torque",
                 "--json", str(js), "--out", str(out), "--rerun", "off"]) == 0
    s = json.loads(js.read_text())
    assert s["outcome"] == "completed" and s["policy"] == "lockstep"
    assert s["repetitions_done"] == s["repetitions_planned"] == 2
    assert s["duration_s"] == pytest.approx(s["cycles"] * DT - DT)
    assert set(s["rms_error_rad"]) == set(ROBOT.joint_names) == set(s["peak_torque_nm"])
    assert all(s["peak_error_rad"][j] >= s["rms_error_rad"][j] for j in ROBOT.joint_names)
    assert s["overruns"] == 0 and set(s["jitter_s"]) >= {"p50", "p99", "max"}
    assert json.loads((out / "summary.json").read_text())["record_rows"] == s["cycles"]
    import pyarrow.parquet as pq

    cycles = pq.read_table(out / "cycles.parquet", columns=["cycle", "run_state"])  # the record as Parquet too
    assert cycles.num_rows == s["cycles"] and cycles.column("cycle").to_pylist() == list(range(s["cycles"]))
    assert "RUNNING" in cycles.column("run_state").to_pylist()
    assert json.loads((out / "meta.json").read_text())["codes"]["run_state"][3] == "RUNNING"
    printed = capsys.readouterr().out
    assert "2/2 repetitions" in printed and "elbow_flexion" in printed
    assert "loop under" not in printed  # lockstep applies no real-time settings: nothing to say
    # a real-time run says which policy the loop had: the one granted, or the normal one when refused
    from exort.assembly.summary import format_summary

    granted = {**s, "policy": "paced", "realtime": {"applied": ["SCHED_FIFO 80"], "warning": None}}
    assert "loop under SCHED_FIFO 80" in format_summary(granted)
    refused = {**s, "policy": "paced", "realtime": {"applied": [], "warning": "SCHED_FIFO 80 (refused)"}}
    assert "loop under the normal policy" in format_summary(refused)


def test_exort_run_without_rtprio_warns_once_and_runs_under_the_normal_policy(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
) -> None:
    """sim.yaml asks for SCHED_FIFO 80; where the OS refuses it the session still runs, with one warning
    saying what to grant, and the summary says the loop had the normal policy."""
    import json
    import os

    from exort.cli import main

    def refuse(*_: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    path = tmp_path / "short.yaml"  # one repetition: it runs in real time
    path.write_text(yaml.safe_dump({**SESSION, "exercises": [{**SESSION["exercises"][0], "repetitions": 1}]}))
    js = tmp_path / "s.json"
    assert main(["run", "--quiet", "--session", str(path), "--controller", "computed_torque", "--hold", "0.1",
                 "--json", str(js), "--out", str(tmp_path / "rec"), "--rerun", "off", "--socket", "off"]) == 0
    s = json.loads(js.read_text())
    assert s["outcome"] == "completed" and s["policy"] == "paced"
    assert s["realtime"]["applied"] == [] and "SCHED_FIFO priority 80" in s["realtime"]["warning"]
    err = capsys.readouterr()
    warned = [line for line in err.err.splitlines() if line.startswith("exort run: warning:")]
    assert len(warned) == 1 and "SCHED_FIFO priority 80" in warned[0] and "CAP_SYS_NICE" in warned[0], err.err
    assert "loop under the normal policy" in err.out
