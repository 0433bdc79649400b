"""The loop's side of telemetry (``ControlLoop._sample``): the diagnostics in the row, whichever way the loop
fills them, and the run totals folded from the ring in batches, equal to a cycle-by-cycle accumulation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from exort.assembly.build import assemble
from exort.controllers.base import Controller
from exort.loop.control_loop import ControlLoop
from exort.loop.totals import FOLD_ROWS
from exort.telemetry.ring import ACTIONS
from exort.trajectory.reference import Reference
from hal.types import FloatArray, JointState
from safety.pass_through import PassThroughSupervisor
from safety.verdict import Action, Verdict

STOP_FROM, STOP_TO = 700, 900  # a supervisor stop in the middle: no diagnostics, torque from limit(None)


class StopInTheMiddle(PassThroughSupervisor):
    def check(self, cycle: int, state: JointState, *, overrun: bool = False) -> Verdict:
        action = Action.STOP if STOP_FROM <= cycle < STOP_TO else Action.CONTROL
        return Verdict(action, "RUNNING" if action is Action.CONTROL else "STOPPING")


class RecordingController(Controller):
    """Wraps a controller and keeps a copy of its diagnostics after every update; with ``shuffle`` it
    returns them in reversed key order every other update (the loop must still put each key in its place)."""

    def __init__(self, inner: Any, shuffle: bool) -> None:
        self.inner, self.shuffle, self.name = inner, shuffle, inner.name
        self.seen: list[dict[str, FloatArray]] = []

    def reset(self, state: JointState, ref: Reference) -> None:
        self.inner.reset(state, ref)

    def update(self, t: float, state: JointState, ref: Reference, dt: float) -> FloatArray:
        tau: FloatArray = self.inner.update(t, state, ref, dt)
        self.seen.append({k: np.array(v, dtype=float) for k, v in self.inner.diagnostics().items()})
        return tau

    def diagnostics(self) -> dict[str, FloatArray]:
        d: dict[str, FloatArray] = self.inner.diagnostics()
        if self.shuffle and len(self.seen) % 2:
            return dict(reversed(d.items()))
        return d


def run_loop(cycles: int, *, shuffle: bool = False, capacity: int = 300) -> tuple[ControlLoop, RecordingController,
                                                                                   FloatArray]:
    built = assemble(controller="adtsmc_exp", fast=True).loop
    ctl = RecordingController(built.controller, shuffle)
    loop = ControlLoop(built.joints, ctl, built.reference, StopInTheMiddle(built.robot.torque_peak), built.robot,
                       built.scheduler, ring_capacity=capacity)
    reader = loop.ring.reader("test")
    blocks: list[FloatArray] = []

    def drain(_: ControlLoop) -> None:
        rows, dropped = reader.drain()
        assert dropped == 0
        blocks.append(rows)

    loop.run(max_cycles=cycles, on_cycle=drain, every=100)
    drain(loop)
    return loop, ctl, np.concatenate(blocks)


def check_diagnostics(loop: ControlLoop, ctl: RecordingController, rows: FloatArray) -> None:
    control = loop.layout.view(rows, "action")[:, 0] == ACTIONS.index("control")
    assert control.sum() == len(ctl.seen) and not control[STOP_FROM:STOP_TO].any()
    keys = list(ctl.seen[0])
    assert keys == ["s", "sigma", "u_dot", "K1", "K2", "d_hat"]  # the adaptive law with a learned disturbance
    for key in keys:
        got = loop.layout.view(rows, f"diag.{key}")
        np.testing.assert_array_equal(got[control], np.array([d[key] for d in ctl.seen]))
        assert np.isnan(got[~control]).all()


def test_the_diagnostics_of_each_control_cycle_are_in_its_row_and_nan_otherwise(tmp_path: Path) -> None:
    loop, ctl, rows = run_loop(1500)
    assert loop._rows._diag_fast  # one concatenate fills the joint channels and the diagnostics
    check_diagnostics(loop, ctl, rows)


def test_diagnostics_in_another_key_order_still_go_to_their_own_channels(tmp_path: Path) -> None:
    loop, ctl, rows = run_loop(1000, shuffle=True)
    check_diagnostics(loop, ctl, rows)


def test_the_run_totals_folded_from_the_ring_equal_a_cycle_by_cycle_accumulation() -> None:
    # a ring barely larger than a fold, so folds straddle its wrap-around; a cycle count that is no multiple
    # of the fold, so reading the totals folds a partial batch
    cycles = 5 * FOLD_ROWS + 37
    loop, _, rows = run_loop(cycles, capacity=FOLD_ROWS + 44)
    lay = loop.layout
    control = lay.view(rows, "action")[:, 0] == ACTIONS.index("control")
    e, tau = lay.view(rows, "e"), lay.view(rows, "tau")
    sum_e2, peak_e, peak_tau = np.zeros(loop.n), np.zeros(loop.n), np.zeros(loop.n)
    for k in range(rows.shape[0]):  # cycle by cycle: what the folded totals must equal
        if control[k]:
            sum_e2 += e[k] * e[k]
            np.maximum(peak_e, np.abs(e[k]), out=peak_e)
        np.maximum(peak_tau, np.abs(tau[k]), out=peak_tau)
    tot = loop.totals
    assert tot.cycles == cycles == rows.shape[0] and tot.control_cycles == control.sum() == cycles - 200
    np.testing.assert_array_equal(tot.sum_e2, sum_e2)  # bit for bit: the same additions in the same order
    np.testing.assert_array_equal(tot.peak_e, peak_e)
    np.testing.assert_array_equal(tot.peak_tau, peak_tau)
    assert (peak_tau > 0).all() and (sum_e2 > 0).all()
    assert loop.summary()["cycles"] == cycles
