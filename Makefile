# covnav: the two commands of a fresh machine are `make demo` and `make test`.
# Both create the virtual environment .venv on first use (Python >= 3.10 with venv needed).

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test lint unit e2e interfaces clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/covnav demo

test: lint $(STAMP)
	$(BIN)/pytest -q

lint: $(STAMP)
	$(BIN)/ruff check common services tests
	$(BIN)/mypy

unit: $(STAMP)
	$(BIN)/pytest -q -m "not e2e"

e2e: $(STAMP)
	$(BIN)/pytest -q -m e2e

interfaces: $(STAMP)
	$(BIN)/covnav interfaces > docs/interfaces.md

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
