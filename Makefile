# The two commands of the README: `make run` and `make test`. Both set up .venv first.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint bench browser postgres clean starters

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/wristpilot serve

browser:
	@scripts/ensure-chromium

postgres:
	@scripts/ensure-postgres

lint: $(STAMP)
	$(BIN)/ruff check .

test: $(STAMP) browser postgres lint
	$(BIN)/pytest -ra

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

starters: $(STAMP)
	$(BIN)/python -m server.recognition.starters

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
