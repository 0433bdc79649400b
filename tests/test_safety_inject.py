"""One test per injected fault kind, through ``exort run --fast --inject KIND@TIME[:JOINT]``.

Each checks, from the summary JSON and the session record (cycles.f64, events.jsonl): the cycle the
fault was detected in against the cycle the recorded data first shows it, the reaction and its
command in that cycle, the final run state, and the event log on disk.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from exort.cli import main
from exort.model import RobotModel
from exort.paths import CONFIG_DIR
from exort.records.record import read_record
from exort.telemetry.ring import ACTIONS, RUN_STATES
from safety.interaction import InteractionSettings
from safety.monitors import MonitorSettings

T = 2.0  # injection time [s]: the session is moving to its first posture
CONTROL, STOP, TORQUE_OFF = (float(ACTIONS.index(a)) for a in ("control", "stop", "torque_off"))


class Run:
    """One drill run and its record."""

    def __init__(self, tmp: Path, spec: str, patient: str = "default") -> None:
        out = tmp / "rec"
        code = main(["run", "--fast", "--quiet", "--rerun", "off", "--session", "shoulder_flexion",
                     "--patient", patient, "--json", str(tmp / "s.json"), "--out", str(out), "--inject", spec])
        self.code = code
        self.summary: dict[str, Any] = json.loads((tmp / "s.json").read_text())
        self.drill: dict[str, Any] = self.summary["faults_injected"][0]
        labels, table = read_record(out)
        self.col = {name: table[:, i] for i, name in enumerate(labels)}
        self.cycle = self.col["cycle"].astype(int)
        self.events = [json.loads(x) for x in (out / "events.jsonl").read_text().splitlines()]

    def at(self, name: str, cycle: int) -> float:
        return float(self.col[name][np.searchsorted(self.cycle, cycle)])

    def check(self, detected: int, reaction: str, final: str) -> None:
        d = self.drill
        assert self.code == 0  # every injected fault was detected
        assert d["detected_cycle"] == detected, d
        assert d["reaction"] == reaction and d["final_state"] == final == self.summary["safety"]["final_state"]
        action = self.at("action", detected)
        assert action == (TORQUE_OFF if reaction == "stop0" else STOP), "the reaction is written in that cycle"
        assert RUN_STATES[int(self.at("run_state", detected))] in ("FAULT", "ESTOP")
        on_disk = [e for e in self.events if e["kind"] == "fault" and e["cycle"] == detected]
        assert on_disk and on_disk[0]["reaction"] == reaction and on_disk[0]["message"]
        assert self.summary["safety"]["events"] == self.events


@pytest.fixture
def drill(tmp_path: Path):  # type: ignore[no-untyped-def]
    return lambda spec, patient="default": Run(tmp_path, spec, patient)


def test_inject_nan(drill) -> None:  # type: ignore[no-untyped-def]
    r = drill(f"nan@{T}:elbow_flexion")
    k = r.drill["inject_cycle"]
    assert r.drill["detected_by"] == "nonfinite_command"
    r.check(k, "stop2", "FAULT")
    assert np.isfinite(r.at("tau.elbow_flexion", k))


def test_inject_push(drill, robot: RobotModel) -> None:  # type: ignore[no-untyped-def]
    """A hand pushes the elbow towards and past its range. Whatever the push shows first in the recorded
    data — the elbow out of range and moving out, any joint over its speed limit, or a tracking error
    beyond the bound — is detected in that very cycle, with that cause's configured reaction."""
    from exort.assembly.safety_config import joint_limits, load_safety
    from exort.trajectory.patient import load_patient
    from safety.reactions import DEFAULT_REACTIONS, Cause

    r = drill(f"push@{T}:elbow_flexion")
    cfg = load_safety()
    patient = load_patient("default", robot)
    limits = joint_limits(cfg, robot, patient.range_of_motion, patient.base_limits.velocity)
    names = robot.joint_names
    q = np.column_stack([r.col[f"q.{j}"] for j in names])
    dq = np.column_stack([r.col[f"dq.{j}"] for j in names])
    q_d = np.column_stack([r.col[f"q_d.{j}"] for j in names])
    mon = cfg.supervisor.monitors
    lo, hi = limits.rom_lo, limits.rom_hi  # the trip points, margin included
    out_of_range = (((q > hi) & (dq > mon.rom_outward_velocity))
                    | ((q < lo) & (dq < -mon.rom_outward_velocity))).any(axis=1)
    overspeed = (np.abs(dq) > limits.velocity_max).any(axis=1)
    # the tracking check runs on the cycle's command, before its reaction: armed while the previous cycle tracked
    controlled = np.concatenate(([True], r.col["action"][:-1] == CONTROL))
    tracking = (np.abs(q - q_d) > np.asarray(mon.tracking_error)).any(axis=1) & controlled
    after = r.cycle >= r.drill["inject_cycle"]
    shows = {"position_rom": out_of_range, "overspeed": overspeed, "tracking_error": tracking}
    first = {cause: int(r.cycle[m & after][0]) for cause, m in shows.items() if (m & after).any()}
    assert first, "the push never showed in the data"
    cause = min(first, key=first.__getitem__)
    assert r.drill["detected_by"] == cause, (r.drill, first)
    reaction = {**DEFAULT_REACTIONS, **cfg.supervisor.reactions}[Cause(cause)]
    r.check(first[cause], reaction.value, "FAULT")
    assert abs(dq[-1]).max() < 0.05  # at rest at the end: held (category 2) or braked (category 1), not dropped


def test_inject_freeze(drill) -> None:  # type: ignore[no-untyped-def]
    r = drill(f"freeze@{T}")
    k = r.drill["inject_cycle"]
    assert r.drill["detected_by"] == "stale_state"
    r.check(k + MonitorSettings().stale_cycles - 1, "stop0", "FAULT")
    assert (r.col["tau.shoulder_flexion"][r.cycle >= r.drill["detected_cycle"]] == 0).all()


def test_inject_overrun(drill) -> None:  # type: ignore[no-untyped-def]
    r = drill(f"overrun@{T}")
    k = r.drill["inject_cycle"]
    assert r.drill["detected_by"] == "overrun_streak"
    r.check(k + MonitorSettings().overrun_streak - 1, "stop1", "FAULT")
    assert r.col["action"][-1] == TORQUE_OFF  # category 1: decelerated, then brakes


def test_inject_controller_exception(drill) -> None:  # type: ignore[no-untyped-def]
    r = drill(f"controller_exception@{T}")
    assert r.drill["detected_by"] == "controller_exception" and "DrillError" in r.drill["message"]
    r.check(r.drill["inject_cycle"], "stop2", "FAULT")


def test_inject_estop(drill) -> None:  # type: ignore[no-untyped-def]
    r = drill(f"estop@{T}")
    k = r.drill["inject_cycle"]
    assert r.drill["detected_by"] == "estop"
    r.check(k, "stop0", "ESTOP")
    after = r.cycle >= k
    assert (r.col["action"][after] == TORQUE_OFF).all()
    assert (r.col["tau.elbow_flexion"][after] == 0).all() and (r.col["dq.elbow_flexion"][r.cycle > k] == 0).all()


def test_inject_saturate_pauses_on_the_persons_torque(drill, robot: RobotModel) -> None:  # type: ignore[no-untyped-def]
    """The person holds the elbow against a command driven to its peak. The default profile bounds the
    person's torque: interaction_torque pauses (yield) in the cycle the recorded τ_int has been above the
    bound for the window's cycles in a row, before the command has been saturated for the saturation time."""
    r = drill(f"saturate@{T}:elbow_flexion")
    bound, window = 15.0, round(InteractionSettings().window * 1000)  # default.yaml's max_interaction_torque
    above = np.abs(r.col["tau_int.elbow_flexion"]) > bound
    streak = np.convolve(above, np.ones(window), "full")[: len(above)] == window  # the last `window` cycles
    tripped = int(r.cycle[np.flatnonzero(streak)[0]])
    assert r.drill["monitor_cause"] == "interaction_torque" and r.drill["monitor_cycle"] == tripped
    assert RUN_STATES[int(r.at("run_state", tripped))] == "PAUSED"
    on_disk = [e for e in r.events if e["cycle"] == tripped and e.get("cause") == "interaction_torque"]
    assert on_disk and on_disk[0]["reaction"] == "yield"
    saturated = r.cycle[np.abs(r.col["tau_ctrl.elbow_flexion"]) >= robot.torque_peak[3]]
    assert np.count_nonzero(saturated <= tripped) < round(MonitorSettings().saturation_time * 1000)


def test_inject_saturate(drill, robot: RobotModel, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """Without an interaction bound in the profile, torque saturation detects the held command."""
    profile = tmp_path / "no_interaction_bound.yaml"
    text = (CONFIG_DIR / "patients" / "default.yaml").read_text(encoding="utf-8")
    profile.write_text("".join(line for line in text.splitlines(keepends=True)
                               if not line.startswith("max_interaction_torque:")), encoding="utf-8")
    r = drill(f"saturate@{T}:elbow_flexion", str(profile))
    assert r.drill["detected_by"] == "torque_saturation"
    sat = r.cycle[np.abs(r.col["tau_ctrl.elbow_flexion"]) >= robot.torque_peak[3]]
    n = round(MonitorSettings().saturation_time * 1000)
    assert sat[n - 1] - sat[0] == n - 1
    r.check(int(sat[0]) + n - 1, "stop2", "FAULT")


@pytest.mark.parametrize("kind", ["freeze", "overrun", "controller_exception", "estop"])
def test_a_joint_on_a_kind_that_acts_on_no_joint_is_refused(kind: str, robot: RobotModel) -> None:
    from exort.operator_io.drills import parse_inject
    from hal.errors import ConfigError

    with pytest.raises(ConfigError, match=rf"^--inject '{kind}@1:elbow_flexion': {kind} does not act on one joint, "
                                          r"so it takes no :elbow_flexion; a JOINT is for nan, push, saturate$"):
        parse_inject(f"{kind}@1:elbow_flexion", robot.joint_names)
    assert parse_inject(f"{kind}@1", robot.joint_names).kind == kind
    assert parse_inject("push@1:elbow_flexion", robot.joint_names).joint == 3


@pytest.mark.parametrize("when", ["inf", "nan", "-1"])
def test_an_injection_time_that_is_not_a_finite_time_is_refused(when: str, robot: RobotModel) -> None:
    from exort.operator_io.drills import parse_inject
    from hal.errors import ConfigError

    with pytest.raises(ConfigError, match=rf"--inject 'push@{when}': TIME {when} must be a finite number of seconds"):
        parse_inject(f"push@{when}", robot.joint_names)


def test_an_injection_at_or_after_the_planned_end_is_refused_before_the_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from exort.operator_io.drills import check_within, parse_inject
    from hal.errors import ConfigError

    names = ["a", "b"]
    check_within([parse_inject("push@2.999", names)], 3.0)
    with pytest.raises(ConfigError, match=r"^--inject 'push@3:b': TIME 3 s is at or after the end of the session "
                                          r"\(3\.000 s planned\)"):
        check_within([parse_inject("nan@1", names), parse_inject("push@3:b", names)], 3.0)
    out = tmp_path / "rec"
    assert main(["run", "--fast", "--quiet", "--rerun", "off", "--session", "shoulder_flexion", "--out", str(out),
                 "--json", str(tmp_path / "s.json"), "--inject", "push@999:elbow_flexion"]) == 2
    err = capsys.readouterr().err
    assert re.fullmatch(r"exort run: error: --inject 'push@999:elbow_flexion': TIME 999 s is at or after the end of "
                        r"session 'shoulder_flexion' \(\d+\.\d{3} s planned\); it must be earlier\n", err), err
    assert not out.exists()  # refused before the session record is made
