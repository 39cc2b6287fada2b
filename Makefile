# isoglide_ros developer entry points. Everything runs in .venv, which is built from
# requirements.txt on first use, with the package itself installed editable (its console
# scripts in .venv/bin), and rebuilt when requirements.txt, setup.py or setup.cfg change.

PYTHON ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.requirements.stamp
TESTS ?= test
# two workers, each test file on one (a module's fixtures run once): the node tests mostly
# wait on DDS, so two halve the wall time on two cores; PYTEST_ARGS= runs them in one
PYTEST_ARGS ?= -n 2 --dist loadfile

# The ROS wheels' .pth re-execs each venv python once with LD_LIBRARY_PATH set and marks
# the environment with this guard; an inherited guard (from another venv's python) would
# stop .venv's python from setting up its own library path.
unexport _ROS_WHEELS_BOOTSTRAP_COMPLETE

.PHONY: all venv test demo bench soak clean

all: test

venv: $(STAMP)

# Depend on the requirements and the package's setup: editing them rebuilds the venv from
# scratch, so packages dropped from the file do not linger. The package goes in editable
# (PEP 660, --use-pep517: the legacy `setup.py develop` would honour setup.cfg's colcon
# script_dir and put the console scripts in .venv/lib/isoglide_ros, not .venv/bin); its
# dependencies are requirements.txt's, pinned.
$(STAMP): requirements.txt setup.py setup.cfg
	@echo "== building $(VENV): ROS 2 Jazzy wheels, numpy, scipy, matplotlib, ... (about a minute the first time)"
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	@echo "== $(VENV): installing requirements.txt"
	$(VPY) -m pip install --disable-pip-version-check --progress-bar on -r requirements.txt
	@echo "== $(VENV): installing isoglide_ros, editable (console scripts in $(VENV)/bin)"
	$(VPY) -m pip install --disable-pip-version-check --no-deps --no-build-isolation \
	  --use-pep517 -e .
	@echo "== $(VENV) ready: put its console scripts on PATH with  export PATH=\"$$PWD/$(VENV)/bin:\$$PATH\""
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
