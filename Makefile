# Two commands do all the set-up on a machine with Python 3.11+ and the package registries:
#   make demo   creates .venv if missing, installs everything, runs the cooperation demo
#   make test   the same set-up, then ruff and the whole pytest suite (two xdist workers;
#               tests marked stress excluded: `make stress` runs those)
# Re-running when nothing changed does not reinstall: the install is recorded in a stamp
# file that depends on the pinned requirements (requirements/*.txt, the one place versions
# are written), setup.py, setup.cfg and package.xml. The package is installed editable, so
# code changes need no reinstall.
#
# With a sourced ROS 2 Jazzy (ROS_DISTRO=jazzy), the venv is made with
# --system-site-packages and uses that rclpy, its messages and its numpy; the ROS wheels
# (requirements/ros-wheels.txt) are skipped.

PYTHON ?= python3
VENV ?= .venv
# --no-compile: pip would byte-compile every file of every package (sympy, numba, pin, the ROS
# wheels: most never imported by a run); Python compiles what is imported, once. Measured
# (same loaded machine, one after the other, 2026-12-17): venv + install 262 s with,
# 197 s without byte-compiling.
PIP_ARGS ?= --progress-bar off --quiet --no-compile
# ... which needs Python to write the .pyc of each module it imports, the first time. With
# PYTHONDONTWRITEBYTECODE set (it is in some CI images and containers) nothing is written, and
# every process of the suite (about 200, most of them nodes) compiled numba, numpy, rclpy and
# this package from source again: 3 s more per node start, measured 2026-12-22 (4.6 s vs 1.6 s
# from start to publishing, numba cache warm). Every target below runs with it unset.
unexport PYTHONDONTWRITEBYTECODE
PYTEST_ARGS ?=
# make test: two workers (this machine has 2 cores), whole files per worker (module fixtures
# run once); each worker reserves its own ROS domain (coop_kinematics/testing/isolation.py).
# --no-loadscope-reorder: files in the order test/conftest.py gives (the slowest first, so
# that the run does not end on one worker with a long file while the other waits).
PYTEST_PARALLEL ?= -n 2 --dist loadfile --no-loadscope-reorder
DEMO_ARGS ?=

VENV_PYTHON := $(VENV)/bin/python

ifeq ($(ROS_DISTRO),jazzy)
ROS_SOURCE := system
VENV_ARGS := --system-site-packages
SYSTEM_SITE_PACKAGES := true
REQUIREMENTS := requirements/base.txt requirements/dev.txt
else
ROS_SOURCE := wheels
VENV_ARGS :=
SYSTEM_SITE_PACKAGES := false
REQUIREMENTS := requirements/ros-wheels.txt requirements/base.txt requirements/dev.txt
endif

STAMP := $(VENV)/.installed-$(ROS_SOURCE)
# A console script of this package: if it is missing (the package was uninstalled), the
# stamp is out of date and the next make reinstalls.
INSTALLED_SCRIPT := $(VENV)/bin/coop_demo

.DEFAULT_GOAL := help
.PHONY: help setup demo demo-servo test stress lint bench bench-quick fuzz clean distclean

help:
	@echo "make demo         set up .venv if needed, run the cooperation demo (coop_demo)"
	@echo "make demo-servo   the cooperative servo demo (coop_servo_demo): a circle in the part frame"
	@echo "make test         set up .venv if needed, run ruff and the whole test suite"
	@echo "make stress       the tests that depend on timing or load (pytest -m stress)"
	@echo "make lint         ruff check"
	@echo "make bench        benchmarks (bench/run.py); make bench-quick for a short run"
	@echo "make fuzz         long randomized reliability tests (pytest -m fuzz)"
	@echo "make clean        remove build output and caches; make distclean also removes $(VENV)"
	@echo "Variables: PYTHON=$(PYTHON) VENV=$(VENV) ROS from: $(ROS_SOURCE)"

setup: $(STAMP)

$(VENV_PYTHON):
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' 2>/dev/null || { \
	  echo "error: Python 3.11 or newer is needed to create $(VENV), but PYTHON=$(PYTHON)" \
	       "is '$$($(PYTHON) --version 2>/dev/null || echo not found)'. Run e.g. make test PYTHON=python3.11" >&2; \
	  exit 1; }
	$(PYTHON) -m venv $(VENV_ARGS) $(VENV)

$(INSTALLED_SCRIPT): ;

$(STAMP): $(REQUIREMENTS) setup.py setup.cfg package.xml $(INSTALLED_SCRIPT) | $(VENV_PYTHON)
	@grep -q "^include-system-site-packages = $(SYSTEM_SITE_PACKAGES)" $(VENV)/pyvenv.cfg || { \
	  echo "error: $(VENV) was not made for ROS from '$(ROS_SOURCE)'" \
	       "(include-system-site-packages should be $(SYSTEM_SITE_PACKAGES));" \
	       "remove it (make distclean) and run make again" >&2; \
	  exit 1; }
	@# colcon run in the repository must not look inside the venv.
	@touch $(VENV)/COLCON_IGNORE
	$(VENV_PYTHON) -m pip install $(PIP_ARGS) $(addprefix -r ,$(REQUIREMENTS))
	@# Editable, built with the pinned setuptools; pyproject.toml makes pip use PEP 660
	@# (console scripts in $(VENV)/bin), never `setup.py develop`.
	$(VENV_PYTHON) -m pip install $(PIP_ARGS) --no-deps --no-build-isolation -e .
	@rm -f $(VENV)/.installed-*
	@touch $@

demo: $(STAMP)
	$(VENV)/bin/coop_demo $(DEMO_ARGS)

demo-servo: $(STAMP)
	$(VENV)/bin/coop_servo_demo $(DEMO_ARGS)

# Lint and tests both run, so one failing does not hide the other; the exit code is the
# first non-zero one (pytest's 5, "no tests collected", counts as a failure).
test: $(STAMP)
	@status=0; \
	echo "$(VENV)/bin/ruff check ."; \
	$(VENV)/bin/ruff check . || status=$$?; \
	echo "$(VENV_PYTHON) -m pytest test/ $(PYTEST_PARALLEL) $(PYTEST_ARGS)"; \
	$(VENV_PYTHON) -m pytest test/ $(PYTEST_PARALLEL) $(PYTEST_ARGS) || { rc=$$?; [ $$status -ne 0 ] || status=$$rc; }; \
	exit $$status

# Stress: tests marked @pytest.mark.stress (pyproject.toml; excluded from make test by its
# addopts): what holds only while the machine keeps up -- a node falling behind a flood, exact
# stale counts of a 100 Hz feeder, detection within stale_timeout + 0.1 s of wall time. Run
# alone (one worker), ideally on an otherwise idle machine.
stress: $(STAMP)
	$(VENV_PYTHON) -m pytest test/ -m stress $(PYTEST_ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .

# Benchmarks: bench/run.py (written with the benchmark issue); --quick is the short run.
bench: $(STAMP)
	$(VENV_PYTHON) bench/run.py

bench-quick: $(STAMP)
	$(VENV_PYTHON) bench/run.py --quick

# Fuzz: tests marked @pytest.mark.fuzz (marker registered in pyproject.toml, e.g. in
# test/test_reliability_fuzz.py) with the long hypothesis profile from test/conftest.py.
# `make test` runs the same tests with the default (short) profile.
fuzz: $(STAMP)
	$(VENV_PYTHON) -m pytest test/ -m fuzz --hypothesis-profile=fuzz $(PYTEST_ARGS)


clean:
	rm -rf build install log dist .pytest_cache .ruff_cache .hypothesis *.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV)
