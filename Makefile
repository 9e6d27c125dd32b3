# Two commands for a fresh machine (see README):
#   make demo   set everything up, then run the main job on the bundled default
#   make test   set everything up, then run the test suite
# make lint: ruff check and ruff format --check (make test runs it first).
# --no-compile: modules are byte-compiled when first imported, not all of torch at install time.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-$(shell cat requirements.txt constraints.txt setup.py | cksum | cut -d' ' -f1)
PYTEST_WORKERS ?= 2

.PHONY: setup demo lint test bench bags clean

$(STAMP): requirements.txt constraints.txt setup.py
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check --upgrade pip==26.3
	$(PY) -m pip install -q --disable-pip-version-check --no-compile -r requirements.txt -c constraints.txt
	$(PY) -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
	rm -f $(VENV)/.installed-*
	touch $@

setup: $(STAMP)

demo: setup
	$(VENV)/bin/repho demo

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: lint
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) test

bags: setup
	$(VENV)/bin/repho bag make-samples --out bags

clean:
	rm -rf build install log .pytest_cache
