# Two commands on a fresh clone: `make run` (the main job) and `make test` (the suite).
# Both create .venv and install the project with its dev extra on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test setup lint bench wheel-check clean

$(STAMP): pyproject.toml scripts/bootstrap.sh
	PY=$(PY) scripts/bootstrap.sh

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/exort run $(ARGS)

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/pytest -q -n auto
	scripts/wheel_check.sh
	scripts/vcan_vm.sh

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

wheel-check: $(STAMP)
	scripts/wheel_check.sh

bench: $(STAMP)
	for f in bench/bench_*.py; do $(BIN)/python $$f || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
