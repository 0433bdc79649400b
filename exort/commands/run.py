"""``exort run``: run a therapy session on the exoskeleton (default: the default session, simulator, real time).

A thin shim: every option is checked here (values, output paths, addresses, the Rerun sinks) before
anything is built; the run is built by ``exort.assembly.build.assemble`` (which also refuses a record the
disk cannot hold) and run by ``exort.assembly.session_runner.run_session``. ``--backend`` offers every
driver in the registry (``hal.registry``); ``--emulate`` runs emulated CAN drives in this process
(``drivers.can_motor.emulator.in_process``). The operator's manual (stops, keys, ``exort ctl``, the record, CAN) is
docs/running-sessions.md.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING

from exort.assembly.build import assemble, default_controller, driver_choices
from exort.telemetry.sinks import add_arguments as add_rerun_arguments
from hal.errors import ConfigError

if TYPE_CHECKING:
    from exort.assembly.session_runner import SessionOptions
    from exort.telemetry.sinks import SinkSpec


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--session", default="shoulder_flexion", help="session YAML (path or name in configs/sessions)")
    p.add_argument("--patient", default="default", help="patient profile YAML (path or name in configs/patients)")
    p.add_argument("--controller", default=None, help=f"controller name or YAML (default: {default_controller()})")
    p.add_argument("--backend", choices=driver_choices(), default="sim", help="joint backend (default: sim)")
    p.add_argument("--deploy", default=None, help="deploy config (default: the backend's, configs/deploy/sim.yaml)")
    p.add_argument("--rate", type=float, default=None, help="control rate [Hz] (default: the deploy config's)")
    p.add_argument("--fast", action="store_true", help="lockstep: simulated time, as fast as the CPU allows")
    p.add_argument("--json", type=Path, default=None, help="also write the summary to this JSON file")
    p.add_argument("--out", type=Path, default=None, help="record directory (default: runs/<session>-<time>)")
    p.add_argument("--hold", type=float, default=1.0, help="seconds to hold after Ctrl-C before stopping (0 to 60)")
    p.add_argument("--quiet", action="store_true", help="no live display (and no operator keys)")
    p.add_argument("--safety", default=None,
                   help="safety config: thresholds, reactions, stop laws (default: configs/safety/default.yaml)")
    p.add_argument("--inject", action="append", default=[], metavar="KIND@TIME[:JOINT]",
                   help="fault drill on the simulator (repeatable): nan, push, freeze, overrun, "
                        "controller_exception, estop, saturate; e.g. push@3.0:elbow_flexion")
    p.add_argument("--emulate", action="store_true",
                   help="--backend can_motor: emulate the drives in this process (python-can's virtual bus reaches "
                        "no other process); --deploy defaults to exo5_virtual")
    p.add_argument("--can-log", type=Path, default=None, metavar="FILE",
                   help="--backend can_motor: capture every CAN frame to FILE (.asc, .blf or .log)")
    p.add_argument("--socket", default=None, metavar="PATH|off",
                   help="control socket for `exort ctl` (default: served in real time at "
                        "$XDG_RUNTIME_DIR/exort/ctl.sock or /tmp/exort-<uid>/ctl.sock; not under --fast unless given; "
                        "a given PATH's folder must exist, mode 0700)")
    add_rerun_arguments(p)


#: the longest hold after Ctrl-C before the stop [s]: an operator waits seconds, not hours
MAX_HOLD_S = 60.0
#: the fastest plotted-signal rate a recording can ask for [Hz]: the loop's own fastest rate (every cycle)
MAX_RERUN_RATE_HZ = 5000.0
#: the deploy config of ``--emulate`` without ``--deploy``
EMULATED_DEPLOY = "exo5_virtual"


def run(args: argparse.Namespace) -> int:
    from exort.assembly.session_runner import run_session

    started = time.strftime("%Y%m%d-%H%M%S")
    options = _checked_options(args, started)  # nothing is built, opened or started before this
    deploy = args.deploy
    if args.emulate:
        if args.backend != "can_motor":
            raise ConfigError(f"--emulate emulates CAN drives: it needs --backend can_motor, not {args.backend}")
        deploy = deploy or EMULATED_DEPLOY
    assembled = assemble(
        session=args.session, patient=args.patient, controller=args.controller, backend=args.backend,
        deploy=deploy, rate=args.rate, fast=args.fast, hold_s=args.hold, safety=args.safety,
        inject=args.inject, can_log=args.can_log, record_folder=args.out or Path("runs"), emulate=args.emulate,
    )
    return run_session(assembled, options)


def _checked_options(args: argparse.Namespace, started: str) -> SessionOptions:
    """Every option's value checked (numbers, output paths, addresses, the Rerun sinks), as the options of
    the run. Raises ConfigError naming the option."""
    from exort.assembly.session_runner import SessionOptions
    from exort.commands.preflight import check_address, check_number, check_output_dir, check_output_file
    from exort.operator_io.socket_path import check_socket_path, default_socket_path
    from exort.records.record import check_not_a_record
    from exort.telemetry.sinks import parse_sinks

    check_number("--hold", args.hold, 0.0, MAX_HOLD_S)
    check_number("--rerun-rate", args.rerun_rate, 0.0, MAX_RERUN_RATE_HZ)
    check_output_dir("--out", args.out)
    if args.out is not None:
        check_not_a_record(args.out)  # never written into: runs started in the same folder would corrupt it
    check_output_file("--json", args.json, created=args.out)  # may go into the record directory
    check_output_file("--can-log", args.can_log)
    socket_path = None if args.socket == "off" else (
        Path(args.socket) if args.socket else (None if args.fast else default_socket_path()))
    if args.socket and socket_path is not None:  # a path given by the user: its folder is not created
        check_socket_path(socket_path, "--socket")
    bind = check_address("--rerun-bind", args.rerun_bind)
    sinks = parse_sinks(args.rerun)
    _check_sinks(sinks or [], bind, args.out)
    return SessionOptions(
        started=started, out=args.out, json_path=args.json, sinks=sinks, bind=bind, rerun_rate_hz=args.rerun_rate,
        socket_path=socket_path,
        socket_given=bool(args.socket), keys=not (args.quiet or args.fast), display=not args.quiet,
    )


def _check_sinks(sinks: list[SinkSpec], bind: str, out: Path | None) -> None:
    """A save sink's file can be written, a serve sink's port listened on, a spawn sink has a viewer."""
    from exort.commands.preflight import check_listen, check_output_file
    from exort.telemetry.sinks import DEFAULT_PORT, display_available

    for s in sinks:
        if s.kind == "save":
            check_output_file("--rerun save", Path(s.arg), created=out)
        elif s.kind == "serve":
            check_listen(f"--rerun serve {s.arg}".rstrip(), bind, int(s.arg or DEFAULT_PORT))
        elif s.kind == "spawn":
            if not display_available():
                raise ConfigError("--rerun spawn: no display or no rerun viewer here; use --rerun serve (then "
                                  "connect a viewer to it) or --rerun save FILE.rrd")
            check_listen("--rerun-bind", bind, 0)
