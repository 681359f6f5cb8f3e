# The two commands of the README: `make demo` and `make test`. Both create or reuse .venv and install the project.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# The CPU build of PyTorch; override with TORCH_SPEC='torch' for the default build of your platform.
TORCH_SPEC ?= torch==2.13.0
OUT ?= runs/demo

.PHONY: demo test setup lint bench

$(VENV)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q "$(TORCH_SPEC)"
	$(BIN)/python -m pip install -q -e ".[dev]"
	touch $@

setup: $(VENV)/.installed
	bash scripts/ensure-gl.sh

demo: setup
	$(BIN)/v2f demo --out $(OUT)

test: setup
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

bench: setup
	$(BIN)/python benchmarks/run.py
