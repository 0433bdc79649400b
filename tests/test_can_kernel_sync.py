"""``bus.sync: kernel``: SYNC from a periodic task (SocketCAN: the kernel's broadcast manager), the loop aligned to it.

In lockstep the periodic task runs on the simulated clock (``pumping_bus.SimulatedPeriodicTask``), so a stall of
the control loop is simulated time that passes without a read: the task keeps its period meanwhile.
"""

from __future__ import annotations

from pathlib import Path

import can
import pytest
from can_rig import Sniffer, config_with, rig, virtual_config

from drivers.can_motor import objects as ob
from exort.assembly.deploy_config import load_deploy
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
