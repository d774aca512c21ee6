# make train [ARGS="hydra overrides"] / make test [ARGS="pytest args"] / make bench
# make lint: ruff check, lint-imports (the import contracts) and mypy (pyproject.toml configures all three)
#
# Uses the active virtualenv or conda env when there is one; otherwise creates .venv here.
# Both distributions (uav-rl and transforms/ torchrl-fd) are installed editable with the dev extra,
# only when the installed copy is missing or older than the pyproject files.

SHELL := /bin/bash
PYTHON_BOOTSTRAP ?= python3
# The CPU wheel this project is developed on; override (e.g. TORCH_SPEC=torch) for a CUDA build.
TORCH_SPEC ?= torch==2.13.0

ifneq ($(strip $(VIRTUAL_ENV)),)
  ENV_DIR := $(VIRTUAL_ENV)
else ifneq ($(strip $(CONDA_PREFIX)),)
  ENV_DIR := $(CONDA_PREFIX)
else
  ENV_DIR := .venv
endif
PYTHON := $(ENV_DIR)/bin/python
STAMP := $(ENV_DIR)/.uav-rl-installed

.PHONY: train test test-slow test-all bench lint install dist test-wheel test-newest exports

$(PYTHON):
	$(PYTHON_BOOTSTRAP) -m venv $(ENV_DIR)

$(STAMP): pyproject.toml transforms/pyproject.toml | $(PYTHON)
	$(PYTHON) -c "import torch" 2>/dev/null || $(PYTHON) -m pip install "$(TORCH_SPEC)"
	$(PYTHON) -m pip install -e ./transforms -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

train: $(STAMP)
	$(PYTHON) -m uav_rl.train $(ARGS)

# The suite runs in TEST_JOBS pytest-xdist workers (2: one per core of the CI machine; 0 runs it in this process,
# e.g. for pdb). Each test file stays in one worker (--dist loadfile), so module fixtures are built once.
TEST_JOBS ?= 2
PYTEST := $(PYTHON) -m pytest -n $(TEST_JOBS) --dist loadfile

test: $(STAMP)
	$(PYTEST) $(ARGS)

# The tests marked slow only (real launchers, Ray, study stages, learning checks): CI runs them after `make test`.
test-slow: $(STAMP)
	$(PYTEST) -m slow $(ARGS)

test-all: $(STAMP)
	$(PYTEST) -m "" $(ARGS)

# A quick perf pass (under a minute): env steps/s on mixed and random maps, printed only (docs untouched); the
# full benches are the modules of bench/perf/ (python -m bench.perf.NAME, each writes its docs section).
bench: $(STAMP)
	$(PYTHON) -m bench.perf.env_throughput --quick $(ARGS)

# The shipped policies' ONNX exports (uav_rl/pretrained/exported/NAME/): fly flies them without torch. Rerun after a
# shipped .pt changes (tests/test_export_runtime.py checks that each export is of the file shipped beside it).
exports: $(STAMP)
	$(PYTHON) -m uav_rl.export.writer $(ARGS)

# All three run even when one fails (every report in one go); the target fails if any of them did.
lint: $(STAMP)
	@status=0; \
	echo "ruff check ."; $(PYTHON) -m ruff check . || status=1; \
	echo "lint-imports"; $(ENV_DIR)/bin/lint-imports --no-cache || status=1; \
	echo "mypy"; $(PYTHON) -m mypy || status=1; \
	exit $$status

# torchrl-fd as an outside user gets it: a wheel and an sdist in dist/torchrl-fd, then its own tests run
# against the installed wheel in a fresh venv (no uav-rl, no source tree on the path).
WHEEL_ENV ?= /tmp/torchrl-fd-wheel-env
dist: $(STAMP)
	rm -rf dist/torchrl-fd
	$(PYTHON) -m build --no-isolation --outdir dist/torchrl-fd transforms

test-wheel: dist
	rm -rf $(WHEEL_ENV) && $(PYTHON_BOOTSTRAP) -m venv $(WHEEL_ENV)
	$(WHEEL_ENV)/bin/python -m pip install --quiet "$(TORCH_SPEC)" dist/torchrl-fd/*.whl pytest hypothesis
	rm -rf $(WHEEL_ENV)/suite && mkdir -p $(WHEEL_ENV)/suite && cp -r transforms/tests transforms/examples transforms/pyproject.toml transforms/README.md $(WHEEL_ENV)/suite/
	cd $(WHEEL_ENV)/suite && $(WHEEL_ENV)/bin/python -c "import torchrl_fd; assert 'site-packages' in torchrl_fd.__file__, torchrl_fd.__file__; print('torchrl-fd', torchrl_fd.__version__, 'from', torchrl_fd.__file__)"
	cd $(WHEEL_ENV)/suite && $(WHEEL_ENV)/bin/python -m pytest -q -p no:cacheprovider tests

# The canary for the next TorchRL: the wheel's tests against the newest torchrl and tensordict pip can get
# (our pin <0.16 ignored: the wheel goes in with --no-deps), so a release that breaks torchrl-fd shows up before
# the pin is widened. .ci/run reports its result without failing on it.
NEWEST_ENV ?= /tmp/torchrl-fd-newest-env
test-newest: dist
	rm -rf $(NEWEST_ENV) && $(PYTHON_BOOTSTRAP) -m venv $(NEWEST_ENV)
	$(NEWEST_ENV)/bin/python -m pip install --quiet "$(TORCH_SPEC)" pytest hypothesis
	$(NEWEST_ENV)/bin/python -m pip install --quiet --upgrade --upgrade-strategy only-if-needed torchrl tensordict
	$(NEWEST_ENV)/bin/python -m pip install --quiet --no-deps dist/torchrl-fd/*.whl
	rm -rf $(NEWEST_ENV)/suite && mkdir -p $(NEWEST_ENV)/suite && cp -r transforms/tests transforms/examples transforms/pyproject.toml transforms/README.md $(NEWEST_ENV)/suite/
	cd $(NEWEST_ENV)/suite && $(NEWEST_ENV)/bin/python -c "import torch, torchrl, tensordict; print('newest: torch', torch.__version__, 'torchrl', torchrl.__version__, 'tensordict', tensordict.__version__)"
	cd $(NEWEST_ENV)/suite && $(NEWEST_ENV)/bin/python -m pytest -q -p no:cacheprovider tests
