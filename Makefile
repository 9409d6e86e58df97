# gear_twin — developer commands. `make help` lists them.
#
# Everything runs from a project venv ($(VENV)) built only from the project's own files:
# requirements.txt (pinned) + an editable install of this package. Commands that may
# start rclpy run inside a loopback-only network namespace (scripts/in-loopback-netns),
# so DDS discovery never leaves the machine.

VENV ?= .venv
PY = $(VENV)/bin/python
PYTHON ?= python3
NETNS = scripts/in-loopback-netns
PYTEST_ARGS ?=
#: pytest worker processes of make test (pytest-xdist; 0 runs in this process)
TEST_WORKERS ?= 2
REPORT ?= reports/demo/index.html

.DEFAULT_GOAL := help
.PHONY: help setup demo test lint bench report report-check figures clean distclean

help:  ## list the targets
	@echo "gear_twin make targets:"
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/^([a-z-]+):.*## (.*)/  make \1\t\2/' | expand -t 22
	@echo "variables: VENV=$(VENV)  PYTHON=$(PYTHON)  PYTEST_ARGS=$(PYTEST_ARGS)  TEST_WORKERS=$(TEST_WORKERS)"

$(VENV)/.installed: requirements.txt setup.py setup.cfg package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -r requirements.txt
	$(PY) -m pip install -q --no-deps --no-build-isolation --use-pep517 -e .
	@touch $@

setup: $(VENV)/.installed  ## create the venv and install the package (editable)

demo: setup  ## the main job on the embedded default config
	$(NETNS) $(VENV)/bin/gear-twin demo

test: setup lint  ## ruff and mypy, then the whole pytest suite in a loopback-only network namespace
	@echo "$(NETNS) $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile $(PYTEST_ARGS)"; \
	rc=0; $(NETNS) $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile $(PYTEST_ARGS) || rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: FAILED: pytest collected no tests (exit 5)" >&2; \
	elif [ $$rc -ne 0 ]; then echo "make test: FAILED: pytest exited $$rc" >&2; fi; \
	exit $$rc

lint: setup  ## ruff with the rule set of ruff.toml, then mypy on the typed layers (setup.cfg [mypy])
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

bench: setup  ## benchmarks of the science core
	$(NETNS) $(VENV)/bin/gear-twin bench

report: setup  ## HTML report with figures
	$(NETNS) $(VENV)/bin/gear-twin report

report-check: setup  ## open REPORT (default reports/demo/index.html) in headless Chromium: images, console errors, screenshot
	$(NETNS) $(PY) -m gear_twin.report.browser_check $(REPORT)

figures: setup  ## regenerate the README figures in docs/figures/
	$(NETNS) $(PY) scripts/readme_figures.py

clean:  ## remove build output and caches (keeps .venv, bags/, reports/)
	rm -rf build install log dist .eggs *.egg-info .pytest_cache .hypothesis .mypy_cache
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

distclean: clean  ## clean, and remove the venv
	rm -rf $(VENV)
