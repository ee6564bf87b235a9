# Set-up from nothing: `make test` and `make demo` create .venv (Python 3.11) from the pinned
# requirements, install the package into it and run.
PYTHON ?= python3.11
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

# ROS 2 traffic stays on this machine, in a domain of this make run's own, and ROS logs go to a
# temporary folder. Values already in the environment (.ci/run, a developer's shell) win.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
ifndef ROS_DOMAIN_ID
export ROS_DOMAIN_ID := $(shell echo $$(( $$$$ % 100 + 1 )))
endif
export ROS_LOG_DIR ?= $(or $(TMPDIR),/tmp)/dula_deba_ros_ros_log

.PHONY: venv test demo lint benchmark clean

venv: $(STAMP)

# Rebuilt whenever the pins or the packaging change. The ignore markers keep colcon and the ament
# linters out of the virtual environment (it holds other packages' package.xml files).
$(STAMP): requirements.txt setup.py setup.cfg package.xml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	touch $(VENV)/COLCON_IGNORE $(VENV)/AMENT_IGNORE
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q test

lint: $(STAMP)
	$(BIN)/python -m pytest -q -m linter test

demo: $(STAMP)
	$(BIN)/dula-deba demo
	$(BIN)/dula-deba bringup --demo --out out/teleop_demo

benchmark: $(STAMP)
	$(BIN)/python benchmarks/scoring.py

clean:
	rm -rf $(VENV) build *.egg-info out
