# Two commands on a fresh machine: `make compare` (the main job) and `make test` (the test suite); `make plan`
# plans the example field.
# Each creates the virtual environment on first use, installing the CPU build of PyTorch where no GPU is
# found (a plain `pip install torch` pulls a CUDA build of several GB), then the package.

VENV ?= .venv
PYTHON ?= python3
TORCH ?= torch==2.13.0
BIN := $(VENV)/bin

.PHONY: compare plan test test-slow test-lowest clean-venv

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

# The lowest stable-baselines3 and sb3-contrib setup.cfg allows, in a venv of their own: the algorithm's tests there.
LOWEST_VENV ?= .venv-lowest
test-lowest:  ## the algorithm's tests with the lowest SB3 and sb3-contrib setup.cfg declares
	$(PYTHON) -m venv $(LOWEST_VENV)
	$(LOWEST_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(LOWEST_VENV)/bin/python -m pip install --quiet "$(TORCH)" || \
		$(LOWEST_VENV)/bin/python -m pip install --quiet "$(TORCH)" --index-url https://download.pytorch.org/whl/cpu
	$(LOWEST_VENV)/bin/python -m pip install --quiet \
		"stable-baselines3==$$(sed -n 's/^ *stable-baselines3>=//p' setup.cfg)" \
		"sb3-contrib==$$(sed -n 's/^ *sb3-contrib>=//p' setup.cfg)" -e ".[tour]" pytest pytest-xdist hypothesis
	$(LOWEST_VENV)/bin/python -c "import stable_baselines3, sb3_contrib; print('stable-baselines3', stable_baselines3.__version__, 'sb3-contrib', sb3_contrib.__version__)"
	$(LOWEST_VENV)/bin/python -m pytest -n 2 -p no:cacheprovider tests/test_discrete_sac.py tests/test_discrete_sac_contract.py tests/test_layers.py

clean-venv:
	rm -rf $(VENV) $(LOWEST_VENV)
