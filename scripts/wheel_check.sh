#!/usr/bin/env bash
# The installed-package check of `make test`: build exort's wheel from the working tree, install it into
# a clean venv and, from an empty folder, run `exort run --fast --quiet` and `exort check` on a shipped
# deploy config. It fails when the wheel misses package data (configs, URDF, EDS) or when a command
# reads or writes beside the source tree.
#
# Dependencies come from a wheelhouse kept in .venv/wheelhouse, at the versions installed in .venv: the
# first run fills it (from the package index), later runs install from it without the network.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$(pwd)
PY=$(.venv/bin/python -c "import sys; print(sys._base_executable)")  # .venv's Python
WHEELHOUSE="$REPO/.venv/wheelhouse"
DEPLOY=${DEPLOY:-exo5_vcan_500hz}
SECONDS=0
lap() { echo "wheel check: $1 (${SECONDS} s)"; }

# The clean venv holds 1.5 GB in 26 000 files: on tmpfs it installs and goes in seconds,
# on a busy disk removing it alone took up to 100 s. TMPDIR, when set, chooses.
tmp=${TMPDIR:-/tmp}
if [ -z "${TMPDIR:-}" ] && [ -w /dev/shm ] && [ "$(df -Pk /dev/shm | awk 'NR == 2 {print $4}')" -gt 4000000 ]; then
    tmp=/dev/shm
fi
work=$(mktemp -d "$tmp/exort-wheel-check.XXXXXX")
trap 'rm -rf "$work"; lap "removed the clean venv"' EXIT
mkdir -p "$work/src" "$work/dist" "$work/empty" "$WHEELHOUSE"

# The working tree's files (tracked and new, not ignored), so no stale build/ or egg-info goes in the wheel.
git ls-files -z --cached --others --exclude-standard | while IFS= read -r -d '' f; do
    [ -e "$f" ] && printf '%s\0' "$f"
done | tar --null -T - -cf - | tar -xf - -C "$work/src"
# The build runs in pip's isolated build env, with pyproject's build-system.requires from the wheelhouse.
build() { .venv/bin/pip wheel --quiet --no-deps --no-index --find-links "$WHEELHOUSE" \
    --wheel-dir "$work/dist" "$work/src"; }
if ! build 2>/dev/null; then
    echo "wheel check: adding the build requirements to $WHEELHOUSE (first run)"
    mapfile -t requires < <(.venv/bin/python -c 'import sys, tomllib
print("\n".join(tomllib.load(open(sys.argv[1], "rb"))["build-system"]["requires"]))' pyproject.toml)
    .venv/bin/pip wheel --quiet --wheel-dir "$WHEELHOUSE" --find-links "$WHEELHOUSE" "${requires[@]}"
    build
fi
wheel=$(ls "$work/dist"/exort-*.whl)
lap "built $(basename "$wheel")"

# Pin the clean venv to .venv's versions; fill the wheelhouse only with what it lacks.
.venv/bin/pip freeze --exclude-editable | grep -v '^exort' > "$work/constraints.txt"
"$PY" -m venv "$work/venv"
install() { "$work/venv/bin/pip" install --quiet --disable-pip-version-check --no-compile --no-index \
    --find-links "$WHEELHOUSE" --constraint "$work/constraints.txt" "$wheel"; }
if ! install 2>/dev/null; then
    echo "wheel check: adding exort's dependencies to $WHEELHOUSE (first run)"
    .venv/bin/pip wheel --quiet --wheel-dir "$WHEELHOUSE" --find-links "$WHEELHOUSE" \
        --constraint "$work/constraints.txt" "$wheel"
    rm -f "$WHEELHOUSE"/exort-*.whl
    install
fi
lap "installed it into a clean venv"

# Each command's output goes to a log, shown when it fails.
quiet() {
    local log="$work/$1.log"; shift
    if ! "$@" >"$log" 2>&1; then
        cat "$log" >&2
        echo "wheel check: FAILED: $*" >&2
        exit 1
    fi
}
cd "$work/empty"
exort="$work/venv/bin/exort"
"$exort" --version
quiet run "$exort" run --fast --quiet
[ -d runs ] || { echo "wheel check: FAILED: exort run left no runs/ in the current folder" >&2; exit 1; }
lap "exort run --fast --quiet"
quiet check "$exort" check "$DEPLOY"
lap "exort check $DEPLOY: passed"
