"""``exort emulate CONFIG``: CiA-402 drive emulators for every drive of a deploy config, on its bus.

The drives move the simulated exo5 (``drivers.sim_backend.Plant``), starting at the patient's rest pose,
so that ``exort run --backend can_motor --deploy CONFIG`` in another process finds five drives that
boot, take their SDO configuration, follow the cyclic exchange and brake, quick-stop or fault like real
ones. That needs a bus two processes share (vcan); on python-can's in-process ``virtual`` interface only
this process reaches the drives, which the command says at start (``exort run --emulate`` is the
one-process way). Faults are injected with ``--fault NODE:KIND[=PARAM]@SECONDS`` (seconds after the first SYNC):
kinds ``overcurrent``, ``following_error``, ``encoder``, ``drop_tpdo`` (=SYNCs, 0 for ever),
``delay_tpdo`` (=seconds), ``silent``, ``bus_off``. Drive events (state transitions, faults, NMT) are
printed as they happen; Ctrl-C stops.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hal.errors import ConfigError

if TYPE_CHECKING:
    from drivers.can_motor.emulator import DriveEmulator

_NUMBER = r"(?:\d+(?:\.\d*)?|\.\d+)"
_FAULT = re.compile(rf"^(?P<node>\d+):(?P<kind>[a-z_]+)(=(?P<param>{_NUMBER}))?@(?P<t>-?{_NUMBER})$")


@dataclass(frozen=True)
class FaultPlan:
    node: int
    kind: str
    parameter: float
    at_s: float


def parse_fault(text: str) -> FaultPlan:
    """``3:overcurrent@5`` → node 3, over-current, 5 s after the first SYNC."""
    from drivers.can_motor.emulator import Fault

    m = _FAULT.match(text)
    kinds = ", ".join(f.value for f in Fault)
    if m is None:
        raise ConfigError(f"--fault {text!r}: expected NODE:KIND[=PARAM]@SECONDS, KIND one of {kinds}")
    if m["kind"] not in {f.value for f in Fault}:
        raise ConfigError(f"--fault {text!r}: unknown fault {m['kind']!r}; one of {kinds}")
    if float(m["t"]) < 0:
        raise ConfigError(f"--fault {text!r}: SECONDS {m['t']} must be >= 0 (after the first SYNC)")
    return FaultPlan(int(m["node"]), m["kind"], float(m["param"] or 0.0), float(m["t"]))


MAX_DURATION_S = 7 * 86400.0  # --duration: a week [s] (without it the emulator runs until Ctrl-C)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="deploy YAML (path or name in configs/deploy)")
    p.add_argument("--clock", choices=("wall", "sync"), default="wall",
                   help="plant time: the wall clock (default) or one cycle per SYNC (lockstep)")
    p.add_argument("--channel", default=None, help="override the config's CAN channel (e.g. vcan0)")
    p.add_argument("--interface", default=None, help="override the config's python-can interface")
    p.add_argument("--fault", action="append", default=[], metavar="NODE:KIND[=P]@T",
                   help="inject a fault T seconds after the first SYNC (repeatable)")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    p.add_argument("--patient", default="default", help="patient profile whose rest pose is the start")
    p.add_argument("--plant-rate", type=float, default=5000.0, metavar="HZ",
                   help="sub-step rate of the simulated plant (default 5000; lower costs less CPU, e.g. 100 "
                        "under the test VM's emulation, where 5 kHz cannot keep up with the wall clock)")
    p.add_argument("--can-log", type=Path, default=None, help="capture the bus to FILE (.asc, .blf, .log)")
    p.add_argument("--quiet", action="store_true", help="do not print drive events")


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from drivers.can_motor.capture import CanCapture
    from drivers.can_motor.config import VIRTUAL_ONE_PROCESS
    from drivers.can_motor.deploy import INTERFACES
    from drivers.can_motor.emulator import build_emulator
    from drivers.sim_backend.build import make_plant
    from exort.assembly.deploy_config import load_deploy
    from exort.model import load_robot
    from exort.trajectory.patient import load_patient

    if args.interface is not None and args.interface not in INTERFACES:
        raise ConfigError(f"--interface {args.interface!r}: not a python-can interface; one of {', '.join(INTERFACES)}")
    from exort.commands.preflight import check_number

    if args.duration is not None:
        check_number("--duration", args.duration, 0.0, MAX_DURATION_S)
    robot = load_robot()
    config = load_deploy(args.config, enforce_bus_load=False, joint_names=robot.joint_names)
    bus = config.bus
    if args.channel or args.interface:
        bus = dataclasses.replace(bus, channel=args.channel or bus.channel, interface=args.interface or bus.interface)
    faults = sorted((parse_fault(f) for f in args.fault), key=lambda f: f.at_s)
    nodes = {d.node_id for d in config.drives}
    for f in faults:
        if f.node not in nodes:
            raise ConfigError(f"--fault: node {f.node} is not in {config.source} (nodes {sorted(nodes)})")
    q0 = load_patient(args.patient, robot).rest
    if not config.rate_hz <= args.plant_rate <= 100_000.0:
        raise ConfigError(f"--plant-rate {args.plant_rate:g} Hz must lie in [{config.rate_hz:g} (the SYNC rate), "
                          "100000]")
    plant = make_plant(robot, rate_hz=args.plant_rate)
    emulator = build_emulator(config, plant, clock=args.clock, q0=q0, bus_config=bus)
    capture = CanCapture(bus, args.can_log) if args.can_log else None
    try:
        emulator.start()
    except Exception as exc:
        if capture is not None:
            capture.stop()
        raise ConfigError(f"cannot open {bus.interface}/{bus.channel}: {exc}") from None
    print(f"exort emulate: {len(config.drives)} CiA-402 drives (nodes {', '.join(map(str, sorted(nodes)))}) on "
          f"{bus.interface}/{bus.channel}, plant clock {args.clock}; Ctrl-C stops", flush=True)
    if bus.interface == "virtual":
        print(f"exort emulate: note: only this process can reach these drives: {VIRTUAL_ONE_PROCESS}", file=sys.stderr,
              flush=True)
    try:
        _serve(emulator, faults, args.duration, args.quiet)
    except KeyboardInterrupt:
        pass
    finally:
        emulator.stop()
        if capture is not None:
            capture.stop()
    c = emulator.counters
    print(f"exort emulate: {c.syncs} SYNCs, {c.received} frames in, {c.sent} out, {c.malformed} malformed, "
          f"{c.unknown} unknown, {c.dropped_tpdos} TPDOs dropped, {c.delayed_tpdos} delayed", flush=True)
    return 0


def _serve(emulator: DriveEmulator, faults: list[FaultPlan], duration: float | None, quiet: bool) -> None:
    """Until ``duration`` [s] (None: for ever): inject each planned fault when its time after the first SYNC
    has come, print the drives' new events (unless ``quiet``), stop at an emulator failure."""
    seen = [0] * len(emulator.drives)
    start = time.monotonic()
    while duration is None or time.monotonic() - start < duration:
        time.sleep(0.05)
        if emulator.error is not None:
            raise RuntimeError("the drive emulator stopped") from emulator.error
        t_sync = emulator.seconds_since_first_sync
        while faults and emulator.counters.syncs and t_sync >= faults[0].at_s:
            f = faults.pop(0)
            emulator.inject(f.node, f.kind, f.parameter)
            print(f"[{t_sync:8.3f} s] injected {f.kind} into node {f.node}", flush=True)
        if not quiet:
            for i, d in enumerate(emulator.drives):
                for text in d.events[seen[i]:]:
                    print(f"[{t_sync:8.3f} s] node {d.id}: {text}", flush=True)
                seen[i] = len(d.events)
