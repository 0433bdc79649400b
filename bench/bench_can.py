"""CAN driver benchmark on python-can's in-process ``virtual`` bus with 5 emulated drives.

Prints:
1. bring-up: NMT reset → OPERATION ENABLED for 5 drives (configure + activate), median of 5;
2. per-cycle cost of the driver's read() + write() on the control thread, as thread CPU time (so the wait
   for the drives' TPDOs is not counted), beside python-can's own cost for the same frames (1 SYNC +
   5 RPDOs sent, 5 TPDOs received) measured in the same run: first with the emulator's thread in the
   process (GIL hand-offs inflate both), then with no other thread (the target's figure): the 5 TPDOs
   queued beforehand by a peer bus, as drives on their own hardware would have them queued; and the
   driver's own Python alone: read() + write() on a scripted bus that answers each SYNC with 5 prepared
   TPDOs and drops what is sent;
3. missed TPDO deadlines over N seconds of simulated time at 500 Hz (emulator on the SYNC clock,
   driver deadline as configured: 0.6 × 2 ms, judged by the frames' bus stamps), twice: with the emulator's
   thread (every cycle waits for the OS to schedule it after the SYNC) and with the emulator pumped inside
   the master's sends (``DriveEmulator.master_bus()``: the drives answer before ``send`` returns, as
   hardware does); both after ``gc.freeze()`` as ``exort run`` does, optionally under SCHED_FIFO (``--fifo``,
   as ``scheduler.fifo_priority`` in a deployment) and paced at 500 Hz (``--paced``) instead of flat out.

Usage: .venv/bin/python bench/bench_can.py [--seconds 60] [--fifo 10] [--paced] [--only deadlines]
"""

from __future__ import annotations

import argparse
import gc
import os
import statistics
import sys
import time
from pathlib import Path

import can
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drivers.can_motor.emulator import build_emulator
from drivers.can_motor.master import CanMotorInterface
from drivers.sim_backend.build import make_plant
from drivers.sim_backend.plant import Plant
from exort.assembly.deploy_config import load_deploy
from exort.model import load_robot
from hal.types import JointCommand

Q0 = np.array([0.3, 0.3, 0.0, 1.0, 0.0])
#: how far ahead [s] the peer bus stamps the TPDOs it queues before a cycle (driver_alone)
_AHEAD = 0.02


def plant() -> Plant:
    return make_plant(load_robot())


class ScriptedBus(can.BusABC):
    """A bus without a peer: every SYNC sent queues ``replies`` (stamped now); everything else is dropped."""

    def __init__(self, replies: list[can.Message]) -> None:
        self.replies = replies
        self.queue: list[can.Message] = []
        super().__init__(channel="scripted")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if msg.arbitration_id == 0x080:
            now = time.time()
            for m in self.replies:
                m.timestamp = now
            self.queue = list(reversed(self.replies))

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return (self.queue.pop() if self.queue else None), False


class _CyclicOnly(CanMotorInterface):
    """The driver without bring-up or power-down (nobody answers SDO on a ScriptedBus, whose drives report
    OPERATION ENABLED whatever they are told): only its cyclic path is timed."""

    def _configure(self) -> None:
        return None

    def _activate(self) -> None:
        return None

    def _deactivate(self) -> None:
        return None


def driver_alone(cycles: int, *, virtual: bool) -> list[float]:
    """read() + write() thread CPU [µs] of a configured, active driver whose drives report OPERATION ENABLED
    (the cyclic steady state), with no other thread in the process.

    ``virtual=False``: on a ScriptedBus (the driver's own Python, no python-can queues).
    ``virtual=True``: on python-can's ``virtual`` bus, with a peer bus that queues the 5 TPDOs before each
    cycle (untimed), stamped ``_AHEAD`` s ahead so that they fall inside the window the SYNC opens: the
    driver's whole read() + write(), python-can's queues included. A cycle in which the machine stalled
    longer than ``_AHEAD`` between the peer's send and the SYNC finds its TPDOs stale; it is not counted.
    """
    robot = load_robot()
    cfg = load_deploy("exo5_virtual")
    # statusword 0x0237 (OPERATION ENABLED), position 4096, torque 16 per drive
    replies = [can.Message(arbitration_id=0x180 + d.node_id, data=bytearray(b"\x37\x02\x00\x10\x00\x00\x10\x00"),
                           is_extended_id=False) for d in cfg.drives]
    peer: can.BusABC | None = None
    bus: can.BusABC
    if virtual:
        bus = can.Bus(interface="virtual", channel="bench-driver-virtual")
        peer = can.Bus(interface="virtual", channel="bench-driver-virtual", preserve_timestamps=True)
    else:
        bus = ScriptedBus(replies)
    drv = _CyclicOnly(cfg, clock="lockstep", bus=bus, deadline_s=0.05)
    drv.configure()
    drv.activate()
    for w in drv.heartbeat.watch:  # as after NMT start: OPERATIONAL, heartbeats not yet due
        w.nmt, w.last_heartbeat = 5, time.monotonic() + 3600.0
    command = JointCommand(robot.gravity(Q0))
    samples = []
    try:
        for k in range(cycles + 500):
            if peer is not None:
                ahead = time.time() + _AHEAD
                for m in replies:
                    m.timestamp = ahead
                    peer.send(m)
            missed = drv.stats.missed_cycles
            t0 = time.thread_time_ns()
            drv.read()
            drv.write(command)
            t1 = time.thread_time_ns()
            if peer is not None:
                while peer.recv(0.0) is not None:
                    pass
            if k >= 500 and drv.stats.missed_cycles == missed:
                samples.append((t1 - t0) / 1e3)
        assert set(drv.drive_states().values()) == {"OPERATION ENABLED"}, drv.drive_states()
        assert len(samples) > cycles // 2, f"only {len(samples)} of {cycles} cycles had their TPDOs on time"
    finally:
        drv.shutdown()
        bus.shutdown()  # the driver leaves a bus it was given to its owner
        if peer is not None:
            peer.shutdown()
    return samples


def bring_up(k: int) -> float:
    cfg = load_deploy("exo5_virtual").replace_bus(channel=f"bench-up-{k}")
    emu = build_emulator(cfg, plant(), clock="sync", q0=Q0).start()
    drv = CanMotorInterface(cfg, clock="lockstep")
    hold = JointCommand(load_robot().gravity(Q0))
    try:
        t = time.perf_counter()
        drv.configure()
        drv.activate()  # up to SWITCHED ON; enable operation goes out with the first command
        while set(drv.drive_states().values()) != {"OPERATION ENABLED"}:
            drv.write(hold)
            drv.read()
        return time.perf_counter() - t
    finally:
        drv.shutdown()
        emu.stop()


def cycle_cost(cycles: int) -> tuple[list[float], list[float], list[float]]:
    """Driver read+write CPU [µs], driver wall [µs], python-can raw-frame CPU [µs]."""
    robot = load_robot()
    cfg = load_deploy("exo5_virtual").replace_bus(channel="bench-cost")
    emu = build_emulator(cfg, plant(), clock="sync", q0=Q0).start()
    drv = CanMotorInterface(cfg, clock="lockstep", deadline_s=0.05)
    cpu, wall, raw = [], [], []
    try:
        drv.configure()
        drv.activate()
        tau = robot.gravity(Q0)
        command = JointCommand(tau)
        for _ in range(cycles):
            w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
            drv.read()
            drv.write(command)
            c1, w1 = time.thread_time_ns(), time.perf_counter_ns()
            cpu.append((c1 - c0) / 1e3)
            wall.append((w1 - w0) / 1e3)
        # python-can alone: the same frames through the driver's own bus object
        bus = drv.bus
        assert bus is not None
        sync = can.Message(arbitration_id=0x080, data=b"", is_extended_id=False)
        rpdos = [can.Message(arbitration_id=0x200 + n, data=bytearray(4), is_extended_id=False) for n in range(1, 6)]
        for _ in range(cycles):
            c0 = time.thread_time_ns()
            bus.send(sync)
            got = 0
            while got < 5:
                msg = bus.recv(0.05)
                if msg is None:
                    break
                got += 0x181 <= msg.arbitration_id <= 0x185
            for m in rpdos:
                m.data[0:2] = b"\x0f\x00"
                bus.send(m)
            raw.append((time.thread_time_ns() - c0) / 1e3)
    finally:
        drv.shutdown()
        emu.stop()
    return cpu, wall, raw


def python_can_alone(cycles: int) -> list[float]:
    """python-can's own cost of the master's side of one cycle on the virtual bus, with no other thread in
    the process [µs of thread CPU]: send SYNC, receive 5 TPDOs (sent beforehand by a second bus, untimed),
    send 5 RPDOs."""
    master = can.Bus(interface="virtual", channel="bench-python-can")
    drives = can.Bus(interface="virtual", channel="bench-python-can")
    sync = can.Message(arbitration_id=0x080, data=b"", is_extended_id=False)
    tpdos = [can.Message(arbitration_id=0x180 + n, data=bytearray(8), is_extended_id=False) for n in range(1, 6)]
    rpdos = [can.Message(arbitration_id=0x200 + n, data=bytearray(4), is_extended_id=False) for n in range(1, 6)]
    samples = []
    try:
        for k in range(cycles + 500):
            for m in tpdos:
                drives.send(m)
            c0 = time.thread_time_ns()
            master.send(sync)
            for _ in tpdos:
                master.recv(0.0)
            for m in rpdos:
                master.send(m)
            c1 = time.thread_time_ns()
            while drives.recv(0.0) is not None:
                pass
            if k >= 500:
                samples.append((c1 - c0) / 1e3)
    finally:
        master.shutdown()
        drives.shutdown()
    return samples


def deadlines(seconds: float, *, inline: bool, paced: bool) -> tuple[int, int, int, float, float]:
    """Lockstep cycles for ``seconds`` of simulated time: (cycles, TPDOs missed, cycles with a miss, longest
    SYNC -> last on-time TPDO [s], wall time [s])."""
    robot = load_robot()
    cfg = load_deploy("exo5_virtual").replace_bus(channel=f"bench-deadline-{inline}")
    emu = build_emulator(cfg, plant(), clock="sync", q0=Q0).start(thread=not inline)
    bus = emu.master_bus() if inline else None
    drv = CanMotorInterface(cfg, clock="lockstep", bus=bus)  # the configured deadline: 0.6 × 2 ms
    n = round(seconds * cfg.rate_hz)
    try:
        drv.configure()
        drv.activate()
        drv.stats.missed_tpdos = drv.stats.missed_cycles = 0
        drv.stats.max_wait_s = 0.0
        gc.collect()
        gc.freeze()
        t = time.perf_counter()
        t_next = time.monotonic()
        for k in range(n):
            state = drv.read()
            drv.write(JointCommand(robot.gravity(state.q)))
            if paced:
                t_next += cfg.period_s
                time.sleep(max(0.0, t_next - time.monotonic()))
            if k % 10000 == 0:
                print(f"    {k}/{n} cycles", file=sys.stderr, flush=True)
        elapsed = time.perf_counter() - t
        gc.unfreeze()
        return n, drv.stats.missed_tpdos, drv.stats.missed_cycles, drv.stats.max_wait_s, elapsed
    finally:
        drv.shutdown()
        if bus is not None:
            bus.shutdown()
        emu.stop()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated seconds at 500 Hz (default 60)")
    ap.add_argument("--cycles", type=int, default=3000, help="cycles for the per-cycle cost (default 3000)")
    ap.add_argument("--fifo", type=int, default=None, metavar="PRIORITY",
                    help="run under SCHED_FIFO at this priority (needs an rtprio limit or root)")
    ap.add_argument("--paced", action="store_true", help="pace the deadline runs at 500 Hz instead of flat out")
    ap.add_argument("--only", choices=("deadlines",), default=None, help="only the deadline runs")
    args = ap.parse_args()
    if args.fifo is not None:  # this (main) thread: the control thread, and the emulator when it is pumped
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.fifo))
    # The emulator's thread shares the GIL and the CPU with the control thread here, and the machine may be
    # shared: print the load so that deadline misses can be read against it.
    policy = f"SCHED_FIFO {args.fifo}" if args.fifo is not None else "SCHED_OTHER"
    print(f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; emulator in the same process; {policy})")
    if args.only is None:
        cost(args)
    for inline in (False, True):
        n, missed, missed_cycles, max_wait, elapsed = deadlines(args.seconds, inline=inline, paced=args.paced)
        how = "pumped in the master's sends" if inline else "on its own thread"
        print(f"deadlines, emulator {how}: {n} cycles ({args.seconds:g} s at 500 Hz, lockstep"
              f"{', paced' if args.paced else ''}, deadline 1.2 ms): {missed} TPDOs missed in {missed_cycles} "
              f"cycles; longest SYNC->last on-time TPDO {max_wait * 1e3:.2f} ms; ran in {elapsed:.1f} s "
              f"(load {os.getloadavg()[0]:.1f})")


def cost(args: argparse.Namespace) -> None:
    """Bring-up time and the per-cycle cost, printed."""
    ups = [bring_up(k) for k in range(5)]
    print(f"bring-up, 5 drives, NMT reset -> OPERATION ENABLED: median {statistics.median(ups) * 1e3:.0f} ms "
          f"(min {min(ups) * 1e3:.0f}, max {max(ups) * 1e3:.0f}; target < 1000 ms)")
    cpu, wall, raw = cycle_cost(args.cycles)
    med_cpu, med_raw = statistics.median(cpu), statistics.median(raw)
    print(f"per cycle, 5 drives: driver read()+write() CPU median {med_cpu:.0f} µs (p99 "
          f"{np.percentile(cpu, 99):.0f}), wall median {statistics.median(wall):.0f} µs incl. waiting for the drives")
    print(f"  python-can alone, same frames (1 SYNC + 5 RPDO sent, 5 TPDO received): CPU median {med_raw:.0f} µs")
    print("  (both with the emulator's thread in this process: GIL hand-offs inflate them; without it:)")
    alone = statistics.median(driver_alone(args.cycles * 3, virtual=False))
    whole = statistics.median(driver_alone(args.cycles * 3, virtual=True))
    raw_alone = statistics.median(python_can_alone(args.cycles * 3))
    print(f"  the driver's read()+write() on the virtual bus, TPDOs queued by a peer bus beforehand: CPU median "
          f"{whole:.1f} µs (target <= 80 µs median)")
    print(f"    python-can alone, same frames, same bus, no other thread: CPU median {raw_alone:.1f} µs")
    print(f"    the driver's share (the two medians' difference): {whole - raw_alone:.1f} µs; its own Python "
          f"(read()+write() on a scripted bus, no python-can queues): CPU median {alone:.1f} µs")

if __name__ == "__main__":
    main()
