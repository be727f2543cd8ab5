# The two set-up commands of the README. Both create .venv and install what they need.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-$(shell cksum < pyproject.toml | cut -d' ' -f1)

.PHONY: start demo test bench lint

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,lint]'
	rm -f $(VENV)/.installed-*
	touch $@

## start: run the dashboard (http://127.0.0.1:8000) on the built-in simulated sensors
start: $(STAMP)
	$(VENV)/bin/gaitdash serve

## demo: simulate a walk and analyse it offline; prints where the results are
demo: $(STAMP)
	$(VENV)/bin/gaitdash demo --out demo-output

## test: run the whole test suite (installs chromium and poppler-utils when missing, as root);
## the real-time tests (marker realtime: timed in the test process, which runs at normal
## priority) in a step of their own, after the rest
test: $(STAMP)
	bash .ci/system-deps
	$(PY) -m pytest -m "not realtime"
	$(PY) -m pytest -m realtime

## lint: ruff check, ruff format --check and mypy (versions pinned in pyproject's lint extra);
## runs all three and fails if any of them found something
LINT_PATHS := backend tests bench migrations
lint: $(STAMP)
	@status=0; \
	for tool in "ruff check $(LINT_PATHS)" "ruff format --check $(LINT_PATHS)" mypy; do \
		echo "$(VENV)/bin/$$tool"; $(VENV)/bin/$$tool || status=1; \
	done; \
	exit $$status

## bench: print the speed and validation figures
bench: $(STAMP)
	$(PY) bench/analyze.py
	$(PY) bench/validate_events.py
	$(PY) bench/validate_turns.py
	$(PY) bench/validate_joint.py
	$(PY) bench/report.py
