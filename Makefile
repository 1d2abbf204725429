# Two entry points for a new user: `make demo` and `make test`.
# Each creates .venv if missing and installs the package with its test extras.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test install clean bench

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/pantosweep irregularity data/synthetic_contact_wire_record.csv --scenario scenarios/paper.toml --out results/demo/irregularity
	$(BIN)/pantosweep shape scenarios/paper.toml --out results/demo/shape
	$(BIN)/pantosweep run scenarios/quick.toml --out results/demo/quick --overwrite  # the demo starts over
	$(BIN)/pantosweep report results/demo/quick

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/tcud_section.py

clean:
	rm -rf results .pytest_cache
