# The two commands of the README: `make run` and `make test`. Both set up .venv first.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test fuzz lint bench browser postgres clean starters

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
	$(BIN)/mypy

# Two workers (the machine's cores); each test file stays on one worker, so a server or a
# browser shared by a file's tests starts once. Hypothesis runs its "ci" profile: the same
# examples on every run (tests/conftest.py).
WORKERS ?= 2
test: $(STAMP) browser postgres lint
	$(BIN)/pytest -ra -n $(WORKERS) --dist loadfile

# Open-ended search: the fuzz suite with ten times the examples, drawn at random, and
# Hypothesis' example database (.hypothesis/), so a failure found once is tried first.
fuzz: $(STAMP)
	$(BIN)/pytest -ra -n $(WORKERS) --dist loadfile --hypothesis-profile=fuzz tests/fuzz

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

starters: $(STAMP)
	$(BIN)/python -m server.recognition.starters

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
