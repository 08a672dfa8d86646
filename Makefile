# Every target creates/updates .venv itself: a fresh clone needs only `make dash` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv dash test test-slow bench lint format clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q "torch==2.13.0"
	# the gpu extra (MuJoCo Warp) too, so its tests run on Warp's CPU device; without it they skip
	$(BIN)/python -m pip install -q -e ".[dev,gpu]" || $(BIN)/python -m pip install -q -e ".[dev]"
	touch $(STAMP)

venv: $(STAMP)

dash: $(STAMP)
	MUJOCO_GL=egl $(BIN)/cassie-dash dash --best-speed --out runs/dash

test: $(STAMP)
	$(BIN)/python -m pytest -q -x --durations=10

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow --durations=10

bench: $(STAMP)
	$(BIN)/cassie-dash bench sim --quick
	$(BIN)/cassie-dash bench env --quick
	$(BIN)/cassie-dash bench train --quick

lint: $(STAMP)
	$(BIN)/ruff format --check src tests
	$(BIN)/ruff check src tests

format: $(STAMP)
	$(BIN)/ruff format src tests
	$(BIN)/ruff check --fix src tests

clean:
	rm -rf $(VENV) runs .pytest_cache
