"""Scheduler: overrun accounting with skip-ahead (fake and real clock), statistics, real-time settings
refusal, and bit-for-bit repeatable lockstep runs of the whole loop."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import threading
import time
import warnings

import numpy as np
import pytest

from drivers.sim_backend.build import make_plant
from drivers.sim_backend.driver import SimJointInterface
from exort.controllers import make_controller
from exort.loop.control_loop import ControlLoop
from exort.loop.cycle_stats import FOLD_CYCLES, Histogram
from exort.loop.realtime_os import RealtimeWarning, apply_realtime
from exort.loop.scheduler import (
    Policy,
    Scheduler,
    SchedulerConfig,
)
from exort.model import load_robot
from exort.telemetry.ring import PHASES
from exort.trajectory.patient import load_patient
from exort.trajectory.session import SessionReference, load_session
from safety.pass_through import PassThroughSupervisor

PERIOD_NS = 1_000_000


class FakeClock:
    """A monotonic clock that only moves when the code under test sleeps or works."""

    def __init__(self) -> None:
        self.now = 10_000_000_000

    def __call__(self) -> int:
        self.now += 100  # every clock read costs 0.1 µs, so busy-waits terminate
        return self.now

    def sleep_until(self, deadline: int) -> None:
        self.now = max(self.now, deadline)

    def work(self, ns: int) -> None:
        self.now += ns


def fake_scheduler(busy_wait_s: float = 50e-6, policy: Policy = "realtime") -> tuple[Scheduler, FakeClock]:
    clock = FakeClock()
    sched = Scheduler(SchedulerConfig(1000.0, policy, busy_wait_s), clock=clock, sleep=clock.sleep_until)
    sched.start()
    return sched, clock


def test_overrun_is_counted_once_and_skips_ahead_to_the_next_future_deadline() -> None:
    sched, clock = fake_scheduler()
    phases = np.zeros(len(PHASES), dtype=np.int64)
    releases = []
    periods = []
    work = [200_000] * 5 + [3_500_000] + [200_000] * 5  # cycle 5 takes 3.5 periods
    for w in work:
        periods.append(sched.wait())
        releases.append(sched.deadline_ns)
        clock.work(w)
        sched.record(phases)
    # cycle 5 started at D5 and ended at D5 + 3.5 P: D6, D7, D8 are missed, cycle 6 runs at D9
    assert periods == [1] * 6 + [4] + [1] * 4
    assert sched.stats.overruns == 1
    assert sched.stats.skipped == 3
    assert all((b - a) % PERIOD_NS == 0 for a, b in itertools.pairwise(releases))
    assert releases[6] - releases[5] == 4 * PERIOD_NS
    assert sched.stats.cycles == len(work)
    # every wake-up is at or just after its deadline (the busy-wait ends within one clock read)
    assert sched.stats.lateness.max_ns <= 200


def test_paced_releases_on_the_same_deadlines_but_the_simulated_time_advances_one_period() -> None:
    sched, clock = fake_scheduler(policy="paced")
    phases = np.zeros(len(PHASES), dtype=np.int64)
    releases, periods = [], []
    for w in [200_000] * 5 + [3_500_000] + [200_000] * 5:  # cycle 5 takes 3.5 periods, as above
        periods.append(sched.wait())
        releases.append(sched.deadline_ns)
        clock.work(w)
        sched.record(phases)
    assert periods == [1] * 11  # the plant is loop-driven: every cycle is one simulated period
    assert (sched.stats.overruns, sched.stats.skipped) == (1, 3)  # the wall clock still shows the stall
    assert releases[6] - releases[5] == 4 * PERIOD_NS and sched.stats.lateness.max_ns <= 200


def test_an_overrun_shorter_than_a_period_still_skips_the_missed_release() -> None:
    sched, clock = fake_scheduler()
    phases = np.zeros(len(PHASES), dtype=np.int64)
    sched.wait()
    clock.work(1_200_000)  # 1.2 periods: D1 is missed, D2 is next
    sched.record(phases)
    assert sched.wait() == 2
    assert (sched.stats.overruns, sched.stats.skipped) == (1, 1)
    clock.work(PERIOD_NS - 1000)  # just in time: no overrun
    sched.record(phases)
    assert sched.wait() == 1
    assert sched.stats.overruns == 1


def test_the_first_cycle_is_released_at_once_and_the_next_one_period_later() -> None:
    sched, clock = fake_scheduler()
    before = clock.now
    assert sched.wait() == 1
    assert clock.now - before < 1000  # no sleep: the first command follows the activation at once
    first = sched.deadline_ns
    sched.record(np.zeros(len(PHASES), dtype=np.int64))
    sched.wait()
    assert sched.deadline_ns - first == PERIOD_NS and clock.now >= sched.deadline_ns


def test_real_clock_overrun_under_an_injected_slow_cycle() -> None:
    """On the real clock, stalls of the machine can only add overruns; the injected one must be seen."""
    sched = Scheduler(SchedulerConfig(200.0, "realtime", 100e-6))  # 5 ms period
    sched.start()
    phases = np.zeros(len(PHASES), dtype=np.int64)
    got = []
    for k in range(12):
        got.append(sched.wait())
        if k == 4:
            time.sleep(0.0175)  # 3.5 periods
        sched.record(phases)
    assert sched.stats.overruns >= 1 and sched.stats.skipped >= 3
    assert got[5] >= 4  # the cycle after the slow one comes 4 (or more) periods later
    assert sum(got) >= 12 + 3


def test_lockstep_never_sleeps_and_counts_no_overruns() -> None:
    sched = Scheduler(SchedulerConfig(1000.0, "lockstep"))
    sched.start()
    t0 = time.perf_counter()
    for _ in range(2000):
        assert sched.wait() == 1
        sched.record(np.full(len(PHASES), 1000, dtype=np.int64))
    assert time.perf_counter() - t0 < 1.0  # 2 s of simulated time, not slept
    s = sched.stats.summary()
    assert s["overruns"] == 0 and s["cycles"] == 2000
    assert s["compute_s"]["p50"] == pytest.approx(6e-6)  # the sum of the phases


def test_histogram_percentiles_match_numpy_to_one_bin() -> None:
    rng = np.random.default_rng(1)
    values = rng.gamma(2.0, 20_000.0, 5000).astype(np.int64)  # ns
    h = Histogram()
    for v in values:
        h.add(int(v))
    for p in (50, 90, 99):
        exact = np.percentile(values, p, method="inverted_cdf")
        assert exact / 1e9 <= h.percentile(p) <= exact / 1e9 + 1e-6
    assert h.max_ns == values.max() and h.count == len(values)
    h.add(10**12)  # beyond the last bin: counted, exact maximum kept
    assert h.max_ns == 10**12 and h.percentile(100) == 1000.0


def _same(a: Histogram, b: Histogram) -> bool:
    return (a.counts, a.count, a.total_ns, a.max_ns) == (b.counts, b.count, b.total_ns, b.max_ns)


def test_buffered_cycle_statistics_are_those_of_adding_every_cycle_at_once() -> None:
    """``record`` buffers the phase times and folds them in batches (``FOLD_CYCLES``); the histograms, read
    at any cycle (not a multiple of the batch), are those of adding each value as it came: negative times
    count as 0, times beyond the last bin land in it with their exact maximum."""
    rng = np.random.default_rng(5)
    work = rng.gamma(2.0, 20_000.0, (3 * FOLD_CYCLES + 37, len(PHASES))).astype(np.int64)
    work[7, 2], work[300, 0], work[301, 5] = -40, 10**11, 50_000_000  # below, far beyond and at the last bin
    for policy in ("lockstep", "realtime"):
        sched, clock = fake_scheduler(policy=policy)  # type: ignore[arg-type]
        phases, compute = {p: Histogram() for p in PHASES}, Histogram()
        for k, row in enumerate(work):
            sched.wait()
            clock.work(int(row.sum()) + 1000 * (k % 7))  # realtime: the compute time is the clock's
            sched.record(row)
            for p, v in zip(PHASES, row.tolist(), strict=True):
                phases[p].add(v)
            compute.add(int(row.sum()) if policy == "lockstep" else clock.now - sched.wake_ns)
            if k in (0, FOLD_CYCLES - 1, FOLD_CYCLES, 2 * FOLD_CYCLES + 5, len(work) - 1):
                assert all(_same(sched.stats.phases[p], phases[p]) for p in PHASES), (policy, k)
                assert _same(sched.stats.compute, compute), (policy, k)
        assert sched.stats.cycles == len(work)
        assert sched.stats.summary()["phases_s"]["control"] == phases["control"].summary()


def test_refused_realtime_settings_give_one_warning_naming_what_to_grant() -> None:
    cfg = SchedulerConfig(1000.0, "realtime", cpus=(4096,))
    applied, warning = apply_realtime(cfg)
    assert applied == [] and warning is not None and "CPU affinity [4096]" in warning
    sched = Scheduler(cfg)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sched.start()
    assert [w.category for w in caught] == [RealtimeWarning]
    assert sched.realtime_warning == warning


def test_realtime_settings_are_not_touched_unless_asked() -> None:
    sched = Scheduler(SchedulerConfig(1000.0, "realtime"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sched.start()
    assert sched.applied == [] and sched.realtime_warning is None


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="busy_wait_s"):
        SchedulerConfig(1000.0, "realtime", busy_wait_s=0.002)
    with pytest.raises(ValueError, match="policy"):
        SchedulerConfig(1000.0, "fast")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="fifo_priority"):
        SchedulerConfig(1000.0, fifo_priority=0)


def run_lockstep(seconds: float, seed: int) -> tuple[np.ndarray, list[str]]:
    """A short session under lockstep with sensor noise; returns the telemetry table and its labels."""
    robot = load_robot()
    patient = load_patient("default", robot)
    session = load_session("elbow_forearm", patient, rate_hz=1000.0)
    plant = make_plant(robot, noise_q=1e-4, noise_dq=2e-3, seed=seed)
    joints = SimJointInterface(plant, robot.joint_names, period_s=1e-3, clock="lockstep", q0=patient.rest)
    joints.configure()
    loop = ControlLoop(
        joints, make_controller("computed_torque", robot), SessionReference(session),
        PassThroughSupervisor(robot.torque_peak), robot, Scheduler(SchedulerConfig(1000.0, "lockstep")),
        ring_capacity=round(seconds * 1000) + 10,
    )
    reader = loop.ring.reader("test")
    loop.run(max_cycles=round(seconds * 1000))
    joints.shutdown()
    rows, dropped = reader.drain()
    assert dropped == 0
    return rows, loop.layout.labels()


def test_lockstep_runs_are_bit_for_bit_repeatable() -> None:
    a, labels = run_lockstep(2.0, seed=3)
    b, _ = run_lockstep(2.0, seed=3)
    c, _ = run_lockstep(2.0, seed=4)
    physical = [i for i, name in enumerate(labels) if not name.startswith("time.")]  # compute times are wall
    assert a.shape == b.shape == (2000, len(labels))
    assert a[:, physical].tobytes() == b[:, physical].tobytes()
    q = [i for i, name in enumerate(labels) if name.startswith("q.")]
    assert a[:, q].tobytes() != c[:, q].tobytes()  # the comparison can fail: another noise seed differs


@pytest.mark.parametrize(("cpus", "message"), [
    ([True], r"scheduler\.cpus: expected a list of CPU indices, got \[True\]"),  # YAML true is no CPU 1
    ([0, False], r"scheduler\.cpus: expected a list of CPU indices, got \[0, False\]"),
    ([], r"scheduler\.cpus: give at least one CPU index \(or leave the key out\)"),
])
def test_a_cpu_list_of_booleans_or_none_is_refused(cpus: list[object], message: str) -> None:
    from hal.config_section import Section
    from hal.errors import ConfigError

    with pytest.raises(ConfigError, match=message):
        SchedulerConfig.from_section(Section({"cpus": cpus}, "deploy.yaml", "scheduler"))
    assert SchedulerConfig.from_section(Section({"cpus": [0, 1]}, "deploy.yaml", "scheduler")).cpus == (0, 1)


@pytest.mark.skipif(not hasattr(os, "SCHED_RESET_ON_FORK"), reason="Linux scheduling policies")
def test_fifo_is_not_inherited_and_stop_gives_the_thread_its_policy_back() -> None:
    """The loop's SCHED_FIFO never reaches a thread or process it starts (a writer, a dump), and ``stop``
    restores the policy and CPUs the thread had (skipped where SCHED_FIFO is not granted)."""
    before = (os.sched_getscheduler(0), os.sched_getaffinity(0))
    sched = Scheduler(SchedulerConfig(1000.0, "realtime", fifo_priority=1, cpus=(min(before[1]),)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RealtimeWarning)
        sched.start()
    try:
        if sched.realtime_warning is not None:
            pytest.skip(f"not granted here: {sched.realtime_warning}")
        assert os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK == os.SCHED_FIFO
        seen: list[int] = []
        t = threading.Thread(target=lambda: seen.append(os.sched_getscheduler(0)))
        t.start()
        t.join()
        child = subprocess.run([sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
                               capture_output=True, text=True, check=True)
        assert seen == [os.SCHED_OTHER] and int(child.stdout) == os.SCHED_OTHER
    finally:
        sched.stop()
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before
    sched.stop()  # idempotent
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before
