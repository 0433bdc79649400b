#!/usr/bin/env bash
# First-use set-up for `make run` / `make test`: system packages (Debian's PostgreSQL server for the
# tuning study test, tests/test_tuning_postgres.py), then .venv with the project and its dev extra.
# Idempotent; re-run after pyproject.toml changes.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-python3}

need_apt=()
command -v "$PY" >/dev/null 2>&1 || need_apt+=(python3)
"$PY" -c "import venv, ensurepip" >/dev/null 2>&1 || need_apt+=(python3-venv)
compgen -G "/usr/lib/postgresql/*/bin/initdb" >/dev/null || command -v initdb >/dev/null 2>&1 || need_apt+=(postgresql)
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "bootstrap: installing system packages: ${need_apt[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq && $SUDO apt-get install -y -qq "${need_apt[@]}"
fi

if [ ! -x .venv/bin/python ]; then
  echo "bootstrap: creating .venv"
  "$PY" -m venv .venv
fi
echo "bootstrap: installing exort and its dev extra into .venv (first time: about a minute)"
.venv/bin/pip install --quiet --upgrade pip
.venv/bin/pip install --quiet -e '.[dev]'
# Rerun ships anonymous usage analytics (to tel.rerun.io); exort's traffic stays on this machine.
.venv/bin/rerun analytics disable >/dev/null 2>&1 || echo "bootstrap: warning: could not disable Rerun analytics"
touch .venv/.installed
