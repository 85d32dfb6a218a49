# Two commands on a fresh machine: `make compare` (the main job) and `make test` (the test suite); `make plan`
# plans the example field.
# Each creates the virtual environment on first use, installing the CPU build of PyTorch where no GPU is
# found (a plain `pip install torch` pulls a CUDA build of several GB), then the package.

VENV ?= .venv
PYTHON ?= python3
TORCH ?= torch==2.13.0
BIN := $(VENV)/bin

.PHONY: compare plan test test-slow clean-venv

$(BIN)/sb3-ecpp: setup.cfg pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	@if command -v nvidia-smi >/dev/null 2>&1; then \
		$(BIN)/python -m pip install --quiet "$(TORCH)"; \
	else \
		$(BIN)/python -m pip install --quiet "$(TORCH)" || \
		$(BIN)/python -m pip install --quiet "$(TORCH)" --index-url https://download.pytorch.org/whl/cpu; \
	fi
	$(BIN)/python -m pip install --quiet -e ".[tests]"
	@touch $@

compare: $(BIN)/sb3-ecpp  ## train DiscreteSAC on Map 1 and compare it with every planner
	$(BIN)/sb3-ecpp compare

plan: $(BIN)/sb3-ecpp  ## plan the example field shipped with the package (a route with its recharge stops)
	$(BIN)/sb3-ecpp plan --overwrite

test: $(BIN)/sb3-ecpp  ## the test suite, on 2 processes (without the slow tests)
	$(BIN)/python -m pytest -n 2 tests

test-slow: $(BIN)/sb3-ecpp  ## the slow tests: processes killed and resumed, performance bars
	$(BIN)/python -m pytest -n 2 -m slow tests

clean-venv:
	rm -rf $(VENV)
