"""``bus.sync: kernel``: SYNC from a periodic task (SocketCAN: the kernel's broadcast manager), the loop aligned to it.

In lockstep the periodic task runs on the simulated clock (``pumping_bus.SimulatedPeriodicTask``), so a stall of
the control loop is simulated time that passes without a read: the task keeps its period meanwhile.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import can
import pytest
from can_rig import Sniffer, config_with, rig, virtual_config

from drivers.can_motor import objects as ob
from exort.assembly.build import plan_driver
from exort.assembly.deploy_config import load_deploy
from exort.loop.scheduler import Scheduler, SchedulerConfig
from exort.model import RobotModel
from hal.errors import ConfigError


def test_the_loop_runs_on_the_kernels_sync_and_catches_up_after_a_stall(robot: RobotModel) -> None:
    cfg = virtual_config().replace_bus(sync="kernel")
    with rig(robot, cfg) as r:
        bus = r.drv.bus
        assert bus is not None
        sent: list[int] = []
        send = bus.send

        def recording(msg: can.Message, timeout: float | None = None) -> None:
            sent.append(msg.arbitration_id)
            send(msg, timeout)

        bus.send = recording  # type: ignore[method-assign]
        sniffer = Sniffer(cfg)
        start = r.time.now()
        state = r.run(20)
        assert (state.status == 0).all(), state.status
        assert ob.SYNC_COB not in sent  # the master sends none itself
        syncs = len([m for m in sniffer.collect() if m.arbitration_id == ob.SYNC_COB])
        assert syncs == round((r.time.now() - start) / cfg.period_s)  # one a period, the loop on each
        r.time.advance(5 * cfg.period_s)  # the control loop stalls for 5 periods; the task does not
        assert len([m for m in sniffer.collect() if m.arbitration_id == ob.SYNC_COB]) == syncs + 5
        state = r.cycle()
        assert (state.status == 0).all(), state.status
        assert r.drv.stats.late_syncs == 4 and r.drv.stats.missed_syncs == 0  # skipped to the newest SYNC
        assert (r.run(5).status == 0).all()
        sniffer.stop()


def test_kernel_sync_needs_socketcan(tmp_path: Path) -> None:
    path = config_with(tmp_path, **{"  max_load: 0.70\n": "  max_load: 0.70\n  sync: kernel\n"})
    with pytest.raises(ConfigError, match=r"bus.sync: SYNC from the kernel's broadcast manager needs interface "
                                          r"socketcan, not virtual"):
        load_deploy(path)


def test_policy_sync_paces_the_loop_on_the_kernels_sync_without_sleeping(robot: RobotModel) -> None:
    """Scheduler policy ``sync`` on the simulated clock: ``wait`` never sleeps (the read waits for the SYNC),
    each cycle begins on the SYNC one period after the last one's, and releases show no lateness. A stall of
    5.5 periods: the next ``wait`` says 5 periods (the read skips to the newest of the 5 SYNCs queued, 4 of
    them skipped: ``late_syncs``), counts one overrun with 4 releases skipped, and the cycle's SYNC is the
    one due 5 periods after the last (the task's period), not the time the late loop took it."""
    cfg = virtual_config().replace_bus(sync="kernel")
    with rig(robot, cfg) as r:
        period_ns = round(cfg.period_s * 1e9)
        slept: list[int] = []
        sched = Scheduler(SchedulerConfig(cfg.rate_hz, "sync", 0.0), clock=lambda: round(r.time.now() * 1e9),
                          sleep=slept.append, release=r.drv.last_sync_ns)
        sched.start()
        syncs, waits = [], []
        for _ in range(20):
            waits.append(sched.wait())
            r.cycle()
            syncs.append(r.drv.last_sync_ns())
        assert slept == [] and waits == [1] * 20
        assert [b - a for a, b in itertools.pairwise(syncs)] == pytest.approx([period_ns] * 19, abs=1)
        assert sched.stats.overruns == 0 and sched.stats.lateness.max_ns == 0
        r.time.advance(5.5 * cfg.period_s)  # the loop stalls; the kernel's task does not
        assert sched.wait() == 5
        assert sched.lateness_s == pytest.approx(0.5 * cfg.period_s, abs=1e-6)  # its SYNC came 0.5 period ago
        state = r.cycle()
        assert (state.status == 0).all(), state.status
        assert r.drv.stats.late_syncs == 4 and sched.stats.overruns == 1 and sched.stats.skipped == 4
        assert r.drv.last_sync_ns() - syncs[-1] == pytest.approx(5 * period_ns, abs=1)
        assert sched.wait() == 1 and slept == []


@pytest.mark.parametrize(("policy", "sync", "message"), [
    ("realtime", "kernel", "policy sync paces the loop on the kernel's SYNC, and bus.sync: kernel needs it"),
    ("sync", "master", "policy sync paces the loop on the kernel's SYNC, and bus.sync: kernel needs it"),
])
def test_policy_sync_and_kernel_sync_go_together(robot: RobotModel, tmp_path: Path, policy: str, sync: str,
                                                 message: str) -> None:
    path = config_with(tmp_path, **{"interface: virtual": "interface: socketcan", "channel: exort": "channel: vcan0",
                                    "  max_load: 0.70\n": f"  max_load: 0.70\n  sync: {sync}\n",
                                    "policy: realtime": f"policy: {policy}"})
    with pytest.raises(ConfigError, match=rf"deploy.yaml: scheduler.policy: {message}"):
        plan_driver("can_motor", str(path), robot)


def test_the_simulator_refuses_policy_sync(robot: RobotModel, tmp_path: Path) -> None:
    path = tmp_path / "sim.yaml"
    path.write_text("scheduler: {rate_hz: 1000, policy: sync}\n")
    with pytest.raises(ConfigError, match=r"sim.yaml: scheduler.policy: policy sync paces the loop on a CAN bus's "
                                          r"kernel SYNC; the simulator has none"):
        plan_driver("sim", str(path), robot)
