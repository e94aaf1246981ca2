# covnav: the two commands of a fresh machine are `make demo` and `make test`.
# Both create the virtual environment .venv on first use (Python >= 3.10 with venv needed),
# installing exactly the versions pinned, with hashes, in requirements-dev.txt (the lock).

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
LOCK := requirements-dev.txt
RUNTIME_LOCK := requirements.txt
BUILD_LOCK := requirements-build.txt
LATEST := .venv-latest
PIP_COMPILE := $(BIN)/pip-compile --quiet --allow-unsafe --generate-hashes --strip-extras \
	--no-emit-index-url --no-emit-find-links

.PHONY: demo test lint lint-latest unit e2e interfaces lock lock-upgrade clean

# The lock pins pip and setuptools too; the project itself goes in editable, without its
# dependencies (they all came from the lock) and built with the locked setuptools.
$(STAMP): $(LOCK) pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --require-hashes -r $(LOCK)
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/covnav demo

test: lint $(STAMP)
	$(BIN)/pytest -q --durations=15

lint: $(STAMP)
	$(BIN)/ruff check bench common services tests
	$(BIN)/mypy

# The same lint against the newest releases the ranges of pyproject.toml admit, in a venv of
# its own (a preview of what `make lock` would bring in).
lint-latest:
	rm -rf $(LATEST)
	$(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/python -m pip install --quiet --upgrade pip
	$(LATEST)/bin/python -m pip install --quiet '.[dev]'
	$(LATEST)/bin/pip list --format=freeze
	$(LATEST)/bin/ruff check bench common services tests
	$(LATEST)/bin/mypy

unit: $(STAMP)
	$(BIN)/pytest -q -m "not e2e"

e2e: $(STAMP)
	$(BIN)/pytest -q -m e2e

interfaces: $(STAMP)
	$(BIN)/covnav interfaces > docs/interfaces.md

# Re-resolve the locks to the newest releases within pyproject.toml's ranges; then run
# `make clean test demo` and commit the locks with what they changed (see README).
# lock: re-resolve after a change to pyproject.toml, keeping every pin that still fits (a new
# dependency gets its newest release, the rest stay); lock-upgrade: move everything to the newest.
lock: $(STAMP)
	$(PIP_COMPILE) $(UPGRADE) --extra dev -o $(LOCK) pyproject.toml
	$(PIP_COMPILE) $(UPGRADE) -o $(RUNTIME_LOCK) pyproject.toml
	$(PIP_COMPILE) $(UPGRADE) --only-build-deps --all-build-deps -o $(BUILD_LOCK) pyproject.toml

lock-upgrade:
	$(MAKE) lock UPGRADE=--upgrade

clean:
	rm -rf $(VENV) $(LATEST) out .pytest_cache .mypy_cache .ruff_cache
