"""``exort ctl pause|resume|stop|estop|reset|end|status``: command a running session from another terminal.

``stop`` brings the arm to a held rest, from which ``resume`` continues; ``end`` ends the session (a
category-2 stop, the hold, then the run exits, as Ctrl-C in its terminal). It talks to the session's
Unix domain socket (owner-only) through ``exort.operator_io.control_client``. Exit status: 0 when the
request was accepted, 1 when the session refused it (the reason is printed, e.g. a reset while a cause
persists), 2 when no session answers, with one line saying why.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from exort.operator_io.control_client import TIMEOUT_S, send_command

MAX_TIMEOUT_S = 600.0  # the longest wait for a reply [s]


def add_arguments(p: argparse.ArgumentParser) -> None:
    from exort.operator_io.control_socket import COMMANDS

    p.add_argument("request", choices=COMMANDS, help="what to ask the running session")
    p.add_argument("--socket", type=Path, default=None,
                   help="control socket (default: $XDG_RUNTIME_DIR/exort/ctl.sock or /tmp/exort-<uid>/ctl.sock)")
    p.add_argument("--json", action="store_true", help="print the raw JSON reply")
    p.add_argument("--timeout", type=float, default=TIMEOUT_S, metavar="S",
                   help="give up when the session has not answered within S seconds (default %(default)g)")


def run(args: argparse.Namespace) -> int:
    from exort.commands.preflight import check_number

    check_number("--timeout", args.timeout, 0.001, MAX_TIMEOUT_S)
    reply = send_command(args.request, args.socket, timeout=args.timeout)
    if args.json:
        print(json.dumps(reply, indent=2))
    elif args.request == "status" and reply.get("ok"):
        status = reply["status"]
        print(f"state {status['state']} (cycle {status['cycle']}, action {status['action']})")
        for key in ("latched_causes", "persisting"):
            if status.get(key):
                print(f"{key.replace('_', ' ')}: " + "; ".join(status[key]))
        extra = {k: v for k, v in status.items() if k not in {"state", "cycle", "action", "latched_causes",
                                                              "persisting", "thermal_fraction"}}
        if extra:
            print(", ".join(f"{k} {v}" for k, v in extra.items()))
    elif reply.get("ok"):
        print(f"{args.request}: {reply.get('before')} -> {reply.get('after')}")
    else:
        print(f"{args.request} refused: {reply.get('reason')}")
    return 0 if reply.get("ok") else 1
