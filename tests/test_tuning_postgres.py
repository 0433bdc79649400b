"""A tuning study on a real PostgreSQL server shared by two ``exort tune --join`` worker processes.

The server is Debian's package (scripts/bootstrap.sh installs it), started here on a fresh data folder in a
temporary directory, listening on 127.0.0.1 and a unix socket in that folder only, with trust
authentication, and stopped and removed afterwards. Run as root, it runs as the package's ``postgres``
user (the server refuses root). Skipped, saying why, where the binaries or the driver are missing or the
server does not start.
"""

from __future__ import annotations

import getpass
import glob
import os
import pwd
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from tune_rig import BUDGET, short_scenarios, tune_args


def _bin_dir() -> Path | None:
    """The newest installed server's bin folder (Debian: /usr/lib/postgresql/<major>/bin)."""
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"), key=lambda p: int(Path(p).parent.parent.name))
    if found:
        return Path(found[-1]).parent
    initdb = shutil.which("initdb")
    return Path(initdb).parent if initdb else None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def postgres_url() -> Iterator[str]:
    pytest.importorskip("psycopg", reason="the PostgreSQL driver is not installed: pip install 'exort[postgres]'")
    bindir = _bin_dir()
    if bindir is None:
        pytest.skip("no PostgreSQL server binaries (initdb): scripts/bootstrap.sh installs Debian's postgresql")
    user = "postgres" if os.geteuid() == 0 else getpass.getuser()
    if os.geteuid() == 0:
        try:
            account = pwd.getpwnam(user)
        except KeyError:
            pytest.skip("running as root and there is no 'postgres' user to run the server as")
    data = Path(tempfile.mkdtemp(prefix="exort-pg-"))
    if os.geteuid() == 0:
        os.chown(data, account.pw_uid, account.pw_gid)
    port = _free_port()
    as_user = {"user": user} if os.geteuid() == 0 else {}
    pgdata = data / "data"

    def pg(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([str(bindir / args[0]), *args[1:]], capture_output=True, text=True, cwd=data,
                              **as_user)  # type: ignore[call-overload]

    init = pg("initdb", "-D", str(pgdata), "-U", user, "--auth=trust", "--no-sync")
    started = init.returncode == 0 and pg(
        "pg_ctl", "-D", str(pgdata), "-l", str(data / "server.log"), "-w", "start",
        "-o", f"-h 127.0.0.1 -p {port} -k {data}").returncode == 0
    try:
        if not started:
            log = (data / "server.log").read_text() if (data / "server.log").exists() else init.stderr
            pytest.skip(f"the PostgreSQL server did not start: {log.strip().splitlines()[-1:]}")
        yield f"postgresql://{user}@127.0.0.1:{port}/postgres"
    finally:
        if started:
            pg("pg_ctl", "-D", str(pgdata), "-m", "fast", "-w", "stop")
        shutil.rmtree(data, ignore_errors=True)


def test_two_workers_share_a_study_on_postgresql(postgres_url: str, tmp_path: Path) -> None:
    """The first worker creates the study; once it has finished a trial it is paused until a second, joined,
    has run one (so the test holds on any machine's speed). Both end with 0,
    both ran trials, and the study holds the whole budget, every trial finished; each worker waits for the
    other's last trials, so both YAMLs name the study's best."""
    import optuna

    scenarios = short_scenarios(tmp_path)
    cmd = [sys.executable, "-m", "exort"]
    args = [[*tune_args(scenarios, tmp_path / f"w{i}" / "dsmc.yaml", "--storage", postgres_url, "--join"),
             "--workers", "1"] for i in (1, 2)]
    first = subprocess.Popen([*cmd, *args[0]], stderr=subprocess.PIPE, text=True)
    assert first.stderr is not None
    lines = [next(line for line in first.stderr if line.startswith("  trial "))]
    first.send_signal(signal.SIGSTOP)  # held until the second has run a trial: sharing, whatever the speeds
    try:
        second = subprocess.Popen([*cmd, *args[1]], stderr=subprocess.PIPE, text=True)
        assert second.stderr is not None
        theirs = [next(line for line in second.stderr if line.startswith("  trial "))]
    finally:
        first.send_signal(signal.SIGCONT)
    theirs += second.stderr.readlines()
    lines += first.stderr.readlines()
    assert first.wait() == 0 and second.wait() == 0, "".join(theirs)
    mine = [sum(line.startswith("  trial ") for line in out) for out in (lines, theirs)]
    assert all(n > 0 for n in mine), mine
    study = optuna.load_study(study_name="dsmc", storage=postgres_url)
    states = [t.state.name for t in study.trials]
    assert BUDGET <= len(states) <= BUDGET + 1 and set(states) <= {"COMPLETE", "PRUNED"}, states  # two may ask at once
    assert sum(mine) == len(states)
    best = min((t for t in study.trials if t.state.name == "COMPLETE"), key=lambda t: (t.value, t.number))
    for i in (1, 2):
        assert f"best trial {best.number}." in (tmp_path / f"w{i}" / "dsmc.yaml").read_text()
