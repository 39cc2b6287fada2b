# isoglide_ros developer entry points. Everything runs in .venv, which is built
# from requirements.txt on first use and rebuilt when requirements.txt changes.

PYTHON ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.requirements.stamp
TESTS ?= test
PYTEST_ARGS ?=

# The ROS wheels' .pth re-execs each venv python once with LD_LIBRARY_PATH set and marks
# the environment with this guard; an inherited guard (from another venv's python) would
# stop .venv's python from setting up its own library path.
unexport _ROS_WHEELS_BOOTSTRAP_COMPLETE

.PHONY: all venv test demo bench soak clean

all: test

venv: $(STAMP)

# Depend on the requirements file: editing it rebuilds the venv from scratch,
# so packages dropped from the file do not linger.
$(STAMP): requirements.txt
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --disable-pip-version-check -q -r requirements.txt
	touch $@

test: $(STAMP)
	$(VPY) -m ruff check isoglide_ros test bench launch
	$(VPY) -m mypy
	$(VPY) -m pytest $(TESTS) $(PYTEST_ARGS)

demo: $(STAMP)
	$(VPY) -m isoglide_ros.cli.demo

# Run every bench/bench_*.py in turn with the source tree importable; the 10-minute soak
# has its own target.
bench: $(STAMP)
	@set -e; for f in bench/bench_*.py; do \
	  echo "== $$f"; PYTHONPATH=.$${PYTHONPATH:+:$$PYTHONPATH} $(VPY) "$$f"; \
	done

soak: $(STAMP)
	PYTHONPATH=. $(VPY) bench/soak_pipeline.py

clean:
	rm -rf $(VENV) build install log .pytest_cache out *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
