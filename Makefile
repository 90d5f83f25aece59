# Two commands on a fresh machine: `make demo` (train + evaluate the default agent) and `make test`.
# Each creates .venv, installs torch first (CPU build; override with TORCH=...), then this package.
PYTHON ?= python3
VENV ?= .venv
TORCH ?= torch==2.13.0
BIN := $(VENV)/bin

.PHONY: install demo test test-fast bench lint clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q "$(TORCH)"
	$(BIN)/pip install -q -e ".[test,mesh,rllib]"
	touch $@

install: $(BIN)/.installed

demo: install
	$(BIN)/python -m torchfabrics.train demo

test: install
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

test-fast: install
	$(BIN)/python -m pytest -q -n 2 --dist loadfile -m "not slow and not learning"

bench: install
	$(BIN)/python -m bench.run_all

lint: install
	$(BIN)/ruff check torchfabrics envs train tests bench examples

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache
