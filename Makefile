PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
# The installer itself is pinned too, so a fresh machine resolves and installs exactly as the lock was made.
PIP_VERSION := 26.3.1
PIP_TOOLS_VERSION := 7.7.0
LOCK_VENV := .venv-lock
LATEST_VENV := .venv-latest
# pip-compile's settings for both lock files (requirements/README.md explains each).
LOCK_FLAGS := --quiet --generate-hashes --allow-unsafe --strip-extras --build-deps-for editable \
	--no-emit-index-url --no-emit-find-links

# The locks are for CPython 3.11: stop with one line where it is missing rather than resolve for another Python.
NEED_PYTHON = @$(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null || \
	{ echo "error: $(PYTHON) is not CPython 3.11, which the locks requirements*.txt are for (PYTHON=/path/to/python3.11 make ...)" >&2; exit 2; }

.PHONY: demo test lint lock lock-upgrade test-latest clean

$(BIN)/python:
	$(NEED_PYTHON)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet pip==$(PIP_VERSION)

# Every package and version comes from the lock (hash-checked); the project itself is installed without
# resolving anything more, and `pip check` confirms the lock satisfies pyproject.toml's ranges.
$(STAMP): requirements.txt pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --require-hashes -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/python -m pip check
	touch $@

$(TEST_STAMP): requirements-test.txt pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --require-hashes -r requirements-test.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/python -m pip check
	touch $@ $(STAMP)

demo: $(STAMP)
	$(BIN)/grasprefine demo --out runs/demo

test: $(TEST_STAMP)
	$(BIN)/ruff check src tests benchmarks requirements
	$(BIN)/python -m pytest -n auto

lint: $(TEST_STAMP)
	$(BIN)/ruff check src tests benchmarks requirements
	$(BIN)/ruff format --check src tests benchmarks requirements

$(LOCK_VENV)/bin/pip-compile:
	$(NEED_PYTHON)
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -m pip install --quiet pip==$(PIP_VERSION) pip-tools==$(PIP_TOOLS_VERSION)

# Re-resolve after a change to pyproject.toml or requirements/holds.txt, keeping every other pin that still fits.
# The runtime lock is resolved within the test lock, so both install the same version of every shared package.
lock: $(LOCK_VENV)/bin/pip-compile
	$(LOCK_VENV)/bin/pip-compile $(LOCK_FLAGS) $(UPGRADE) --extra test -c requirements/holds.txt \
		-o requirements-test.txt pyproject.toml
	$(LOCK_VENV)/bin/pip-compile $(LOCK_FLAGS) --extra serve -c requirements-test.txt -o requirements.txt pyproject.toml
	@echo "lock written; now follow 'When the lock changes' in requirements/README.md"

# Move every pin to the newest release that pyproject.toml's ranges and requirements/holds.txt allow.
lock-upgrade:
	$(MAKE) lock UPGRADE=--upgrade

# The suite under the newest releases pyproject.toml's ranges allow, in a separate environment (not the lock).
# torch stays at the CPU build the lock names: a newer one from the registry is a CUDA build of several GB.
test-latest:
	$(NEED_PYTHON)
	rm -rf $(LATEST_VENV)
	$(PYTHON) -m venv $(LATEST_VENV)
	$(LATEST_VENV)/bin/python -m pip install --quiet --upgrade pip
	grep -E '^torch==' requirements-test.txt | cut -d' ' -f1 > $(LATEST_VENV)/torch-hold.txt
	$(LATEST_VENV)/bin/python -m pip install --quiet --upgrade -c $(LATEST_VENV)/torch-hold.txt -e ".[test]"
	$(LATEST_VENV)/bin/python -m pip freeze --all --exclude-editable > $(LATEST_VENV)/versions.txt
	@echo "versions that differ from requirements-test.txt:"
	@$(LATEST_VENV)/bin/python requirements/differences.py requirements-test.txt $(LATEST_VENV)/versions.txt
	$(LATEST_VENV)/bin/python -m pytest -n auto

clean:
	rm -rf $(VENV) $(LOCK_VENV) $(LATEST_VENV) runs .pytest_cache
