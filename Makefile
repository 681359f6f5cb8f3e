# The two commands of the README: `make demo` and `make test`. Both create or reuse .venv and install the project.
# `make check` is the edit loop's fast tier: lint and the tests not marked slow (emulators, Ray, campaigns, Mask R-CNN).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# PyTorch with torchvision (Mask R-CNN); this pair is a CUDA build that also runs on the CPU.
# Override with TORCH_SPEC='torch torchvision' for the default builds of your platform.
TORCH_SPEC ?= torch==2.14.1 torchvision==0.29.1
OUT ?= runs/demo

.PHONY: demo test check setup lint bench

$(VENV)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(TORCH_SPEC)
	$(BIN)/python -m pip install -q -e ".[dev,vision,ray,hw,rl,dataset]"
	touch $@

setup: $(VENV)/.installed
	bash scripts/ensure-gl.sh
	bash scripts/ensure-browser.sh
	bash scripts/ensure-lerobot.sh $(VENV)/lerobot-site $(BIN)/python

demo: setup
	$(BIN)/v2f demo --out $(OUT)

check: setup
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -m "not slow and not hardware"

test: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -q -m "not hardware"

bench: setup
	$(BIN)/python benchmarks/run.py
