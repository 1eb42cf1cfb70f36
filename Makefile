# Two entry points (see README): `make report` and `make test`.
# Both create the project virtual environment from the lock file when it is missing.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: report test bench lock clean-results venv calibration calibration-check

venv: $(STAMP)

$(STAMP): requirements.lock pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.lock
	$(BIN)/python -m pip install --quiet --no-deps -e .
	@touch $(STAMP)

report: $(STAMP)
	. $(BIN)/activate && snakemake --cores 2 report

test: $(STAMP)
	. $(BIN)/activate && python -m pytest -q

bench: $(STAMP)
	. $(BIN)/activate && python benchmarks/run_all.py

# the committed discrepancy calibration record (docs/discrepancy.md): recompute it (about a minute
# of CPU) after a change of its inputs, or check that it is fresh (exit 1 when stale)
calibration: $(STAMP)
	. $(BIN)/activate && rigenergy calibrate --write --workers 2

calibration-check: $(STAMP)
	. $(BIN)/activate && rigenergy calibrate

lock:
	$(BIN)/python -m pip freeze --exclude-editable | grep -v '^rigenergy' > requirements.lock

clean-results:
	rm -rf results reports/report.html .snakemake
