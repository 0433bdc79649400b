"""SYNC period jitter on SocketCAN: sent from user space (the control loop's own send) against the kernel's
broadcast manager (python-can ``send_periodic``, a BCM task), in one run, on one channel.

Each sender sends ``--frames`` SYNCs (COB-ID 0x080, no data) every ``--period-ms`` from a forked process; a
raw socket in this process (a 4 MiB receive buffer, so that no frame is dropped while it reads) receives
them, and each frame's kernel receive stamp (SocketCAN's, on the host's clock) gives the periods between
consecutive SYNCs. The user-space sender paces itself as the master's loop does (absolute deadlines on the
monotonic clock, ``time.sleep`` to each); with ``--stall-threads`` N (default 2), N Python threads in the
sending process spin for the whole measurement, holding the GIL in turns, as a busy process (telemetry,
the controller) would. The BCM task runs in the kernel and needs no Python thread at all.

Prints, per sender: frames received, the period's mean, and the jitter |period - nominal| at p50, p99 and
max [µs]. Needs a SocketCAN interface with the can-bcm module (``scripts/vcan_vm.sh`` runs it in a VM:
``VCAN_VM_BENCH="bench/bench_sync_jitter.py" scripts/vcan_vm.sh``).

Usage: .venv/bin/python bench/bench_sync_jitter.py [--channel vcan0] [--period-ms 2] [--frames 2000]
                                                  [--stall-threads 2]
"""

from __future__ import annotations

import argparse
import multiprocessing
import socket
import threading
import time
from collections.abc import Callable

import can
import numpy as np

SYNC = can.Message(arbitration_id=0x080, data=b"", is_extended_id=False)


def receive(channel: str, frames: int, period: float) -> Callable[[], list[float]]:
    """A raw socket collecting ``frames`` SYNC receive stamps (started now); call the result to get them."""
    bus = can.Bus(interface="socketcan", channel=channel)
    bus.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)  # type: ignore[attr-defined]
    stamps: list[float] = []

    def collect() -> None:
        deadline = time.monotonic() + frames * period * 3 + 5.0
        while len(stamps) < frames and time.monotonic() < deadline:
            msg = bus.recv(0.5)
            if msg is not None and msg.arbitration_id == 0x080:
                stamps.append(msg.timestamp)

    thread = threading.Thread(target=collect, daemon=True)
    thread.start()

    def result() -> list[float]:
        thread.join()
        bus.shutdown()
        return stamps

    return result


def user_space(bus: can.BusABC, frames: int, period: float) -> None:
    """SYNC from this thread: absolute deadlines, a sleep to each, as the master's realtime loop."""
    next_at = time.monotonic()
    for _ in range(frames):
        bus.send(SYNC)
        next_at += period
        delay = next_at - time.monotonic()
        if delay > 0:
            time.sleep(delay)


def kernel(bus: can.BusABC, frames: int, period: float) -> None:
    """SYNC from the kernel's broadcast manager for ``frames`` periods."""
    task = bus.send_periodic(SYNC, period, store_task=False)
    time.sleep(frames * period)
    task.stop()


def stall(threads: int, stop: threading.Event) -> list[threading.Thread]:
    def spin() -> None:
        x = 0
        while not stop.is_set():
            x += 1

    started = [threading.Thread(target=spin, daemon=True) for _ in range(threads)]
    for t in started:
        t.start()
    return started


def sender(send: Callable[[can.BusABC, int, float], None], args: argparse.Namespace) -> None:
    """The sending process: ``send`` with the spinning threads beside it."""
    bus = can.Bus(interface="socketcan", channel=args.channel)
    stop = threading.Event()
    spinners = stall(args.stall_threads, stop)
    try:
        send(bus, args.frames, args.period_ms / 1e3)
    finally:
        stop.set()
        for t in spinners:
            t.join()
        bus.shutdown()


def measure(name: str, send: Callable[[can.BusABC, int, float], None], args: argparse.Namespace) -> str:
    collected = receive(args.channel, args.frames, args.period_ms / 1e3)
    child = multiprocessing.get_context("fork").Process(target=sender, args=(send, args))
    child.start()
    child.join()
    period = args.period_ms / 1e3
    stamps = np.array(collected())
    periods = np.diff(stamps)
    jitter = np.abs(periods - period) * 1e6
    if not len(jitter):
        return f"{name:<12} {len(stamps):>7}  (too few frames)"
    p50, p99 = np.percentile(jitter, [50, 99])
    return (f"{name:<12} {len(stamps):>7} {periods.mean() * 1e3:>11.4f} {p50:>9.1f} {p99:>9.1f} "
            f"{jitter.max():>9.1f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--channel", default="vcan0")
    p.add_argument("--period-ms", type=float, default=2.0)
    p.add_argument("--frames", type=int, default=2000)
    p.add_argument("--stall-threads", type=int, default=2)
    args = p.parse_args()
    print(f"SYNC every {args.period_ms:g} ms on {args.channel}, {args.frames} frames per sender, "
          f"{args.stall_threads} spinning Python threads in the sending process")
    print(f"{'sender':<12} {'frames':>7} {'period [ms]':>11} {'p50 [µs]':>9} {'p99 [µs]':>9} {'max [µs]':>9}")
    print(measure("user space", user_space, args))
    print(measure("kernel BCM", kernel, args))


if __name__ == "__main__":
    main()
