# piezo-smc: `make run` regenerates results/, `make test` runs the test suite without the
# tests marked slow (on every core, pytest-xdist), `make test-slow` the slow ones: two at a time,
# then those that signal processes at chosen moments (marked alone) one at a time; CI runs both (.ci/run).
# `make docs` builds the documentation site into site/ (mkdocs, warnings as errors; the quick tests build it too).
# All install what is missing first (Debian packages for ngspice, then a .venv);
# the tests also install Debian's Chromium for the browser test of the report.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
DEBS   := ngspice libngspice0 libngspice0-dev
TEST_DEBS := chromium
SUDO   := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
STAMP  := $(VENV)/.installed

.PHONY: run test test-slow install system-deps test-deps debs bench netlists docs clean

run: install
	$(VENV)/bin/piezo-smc run

test: install test-deps
	$(PY) -m pytest -m "not slow" -n auto

test-slow: install test-deps
	$(PY) -m pytest -m "slow and not alone" -n 2 --durations=15
	$(PY) -m pytest -m "slow and alone" --durations=5

bench: install
	$(PY) scripts/benchmark.py --full-run

netlists: install
	$(VENV)/bin/piezo-smc netlists

docs: install
	$(PY) -m mkdocs build --strict --site-dir site

install: system-deps $(STAMP)

# Install the Debian packages only when one is missing (dpkg-query answers quickly).
system-deps:
	@$(MAKE) --no-print-directory debs PACKAGES="$(DEBS)"

test-deps:
	@$(MAKE) --no-print-directory debs PACKAGES="$(TEST_DEBS)"

debs:
	@missing=""; for p in $(PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

# constraints.txt pins every package at the version the frozen designs and predictions were verified with.
$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[test,cluster,docs]'
	touch $(STAMP)

clean:
	rm -rf $(VENV) results site .pytest_cache
