"""Sessions and socket clients at once: rows lost by the records, and the e-stop's latency in cycles.

Starts ``--sessions`` (10) ``exort run --fast --quiet`` processes in parallel, each with its own record
folder (``--out``) and its own control socket (``--socket``, in a 0700 folder), on a long cyclic session
(a temporary session YAML, ``REPETITIONS`` swings of ``PERIOD_S``; it would run for ~15 simulated
minutes). Once every session's ``status`` says RUNNING, ``--clients`` (50) socket clients are connected, spread
over the sessions: half idle (connected, silent), half slow-loris (a partial line, never finished). After
``SETTLE_S``, each session gets one ``estop`` through the real client (``control_client.send_command``), all at once,
one thread per session, and its run ends when the stop has settled.

The latency of an e-stop is counted in control cycles: from the cycle in which the server took the line
(``ControlServer(cycle=...)`` writes it into the cause: ``control_socket.ARRIVED``) to the cycle of the
ESTOP transition in the session's ``events.jsonl``. Rows lost: the record's ``cycle`` column must hold
every cycle from 0 up to the summary's ``cycles`` (``read_record``); each missing one is a row lost.
Lockstep (``--fast``) runs its cycles back to back, so a cycle here is far shorter than 1 ms.

Run: ``nice -n 19 .venv/bin/python bench/bench_load.py [--sessions 10] [--clients 50]``.
"""

from __future__ import annotations

import argparse
import json
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exort.operator_io.control_client import send_command
from exort.operator_io.control_socket import ARRIVED, CAUSE
from exort.records.record import SUMMARY, read_record
from exort.records.replay import EVENTS
from hal.errors import HalError

#: the swings of the session's one cyclic exercise, and their period [s]: far more than the bench needs
REPETITIONS, PERIOD_S = 150, 6.0
#: how long the bench waits for a session's socket, and for a session to end [s] (bounds; no figure)
START_TIMEOUT_S, END_TIMEOUT_S = 120.0, 300.0
#: the pause between connecting the clients and the e-stops, for the servers to accept them [s]
SETTLE_S = 0.5
_ARRIVAL = re.compile(re.escape(ARRIVED).replace(r"\{cause\}", re.escape(CAUSE)).replace(r"\{cycle\}", r"(\d+)"))

SESSION_YAML = f"""\
name: load_bench
description: "bench_load: one long cyclic exercise, ended by an e-stop"
units: deg
home: {{shoulder_flexion: 10, shoulder_abduction: 10, shoulder_rotation: 0, elbow_flexion: 20, forearm_pronation: 0}}
exercises:
  - name: "Pendulum"
    kind: cyclic
    repetitions: {REPETITIONS}
    center: {{shoulder_flexion: 25}}
    amplitude: {{shoulder_flexion: 20}}
    period: {PERIOD_S}
"""


@dataclass
class Session:
    """One ``exort run`` process, its record folder and its socket."""

    out: Path
    sock: Path
    proc: subprocess.Popen[bytes]
    reply: dict[str, object] | str = "not sent"


def start(work: Path, session_file: Path, index: int) -> Session:
    folder = work / f"s{index}"
    folder.mkdir(mode=0o700)
    out, sock = work / f"run{index}", folder / "ctl.sock"
    cmd = [sys.executable, "-m", "exort", "run", "--fast", "--quiet", "--session", str(session_file),
           "--out", str(out), "--socket", str(sock)]
    log = (work / f"run{index}.log").open("wb")
    return Session(out, sock, subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT))


def wait_running(s: Session) -> None:
    """Until the session's ``status`` on its socket says RUNNING (its exercise has begun)."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline and s.proc.poll() is None:
        try:
            if send_command("status", s.sock)["status"]["state"] == "RUNNING":
                return
        except HalError:
            pass  # not serving yet
        time.sleep(0.1)
    raise SystemExit(f"session {s.out}: not RUNNING on {s.sock} within {START_TIMEOUT_S:g} s "
                     f"(exit {s.proc.poll()}; see {s.out.name}.log)")


def connect_clients(sessions: list[Session], count: int) -> list[socket.socket]:
    """``count`` clients, round-robin over the sessions, alternately idle and slow-loris."""
    clients = []
    for i in range(count):
        c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        c.connect(str(sessions[i % len(sessions)].sock))
        if i % 2:
            c.sendall(b"est")  # a slow-loris: a partial line, never finished
        clients.append(c)
    return clients


def estop(s: Session) -> None:
    try:
        s.reply = send_command("estop", s.sock)
    except HalError as exc:
        s.reply = str(exc)


def latency_cycles(out: Path) -> int | None:
    """Cycles from the e-stop's arrival to the ESTOP transition in ``events.jsonl`` (None: none found)."""
    for line in (out / EVENTS).read_text().splitlines():
        e = json.loads(line)
        m = _ARRIVAL.fullmatch(str(e.get("cause", "")))
        if e.get("kind") == "transition" and e.get("event") == "estop" and m:
            return int(e["cycle"]) - int(m.group(1))
    return None


def rows_lost(out: Path) -> int:
    """Cycles of ``0 .. summary cycles - 1`` with no row in the record (a row past them counts too)."""
    cycles = int(json.loads((out / SUMMARY).read_text())["cycles"])
    labels, table = read_record(out)
    recorded = np.unique(table[:, labels.index("cycle")].astype(np.int64))
    inside = recorded[(recorded >= 0) & (recorded < cycles)]
    return cycles - len(inside) + (len(recorded) - len(inside))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=10, help="exort run processes in parallel (default 10)")
    ap.add_argument("--clients", type=int, default=50, help="idle and slow-loris socket clients (default 50)")
    args = ap.parse_args()
    wall0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="exort-load-") as tmp:
        work = Path(tmp)
        work.chmod(0o700)
        session_file = work / "load_bench.yaml"
        session_file.write_text(SESSION_YAML)
        sessions = [start(work, session_file, i) for i in range(args.sessions)]
        try:
            for s in sessions:
                wait_running(s)
            clients = connect_clients(sessions, args.clients)
            time.sleep(SETTLE_S)
            sent = time.perf_counter()
            senders = [threading.Thread(target=estop, args=(s,)) for s in sessions]
            for t in senders:
                t.start()
            for t in senders:
                t.join()
            codes = [s.proc.wait(END_TIMEOUT_S) for s in sessions]
            ended = time.perf_counter() - sent
            for c in clients:
                c.close()
        finally:
            for s in sessions:
                if s.proc.poll() is None:
                    s.proc.kill()
        wall = time.perf_counter() - wall0
        report(sessions, codes, args, (wall, ended))


def report(sessions: list[Session], codes: list[int], args: argparse.Namespace, walls: tuple[float, float]) -> None:
    latencies, lost = [], 0
    for s, code in zip(sessions, codes, strict=True):
        lat = latency_cycles(s.out)
        lost += rows_lost(s.out)
        if lat is None:
            print(f"  {s.out.name}: no e-stop from the socket in its events (exit {code}; reply {s.reply})")
        else:
            latencies.append(lat)
    print(f"{args.sessions} sessions (exort run --fast) in parallel, {args.clients} idle/slow-loris clients; "
          f"exit codes {sorted(set(codes))}")
    print(f"  {'rows lost (all records)':<44} {lost:>10d}")
    if latencies:
        p99 = float(np.percentile(latencies, 99))
        print(f"  {'e-stop latency p50 / p99 / max':<44} {statistics.median(latencies):>10.1f} / {p99:.1f} / "
              f"{max(latencies)} cycles ({len(latencies)} e-stops)")
    print(f"  {'wall time (all), e-stops sent -> all ended':<44} {walls[0]:>10.1f} s, {walls[1]:.1f} s")


if __name__ == "__main__":
    main()
