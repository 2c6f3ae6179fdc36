# `make demo` and `make test` do all the set-up: the venv, the pinned dependencies, the editable
# packages and the colcon workspace. docker/Dockerfile runs the same steps.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
PKGS := bresa_msgs_py bresa_core bresa_controller bresa_sim bresa_agent
SRC := $(addprefix ros2_ws/src/,$(PKGS))
INTERFACES := ros2_ws/src/bresa_interfaces

# DDS discovery stays on this machine (the README's "DDS network" says how a robot network widens it).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PYTHONUNBUFFERED := 1

DEMO_OUT ?= runs/demo
DEMO_SEEDS ?= 0 1

.PHONY: all install install-dev build demo lint test test-fast bench faults lock clean

all: build

$(VENV)/.installed: requirements.txt requirements-build.txt $(addsuffix /setup.py,$(SRC))
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt -r requirements-build.txt
	$(BIN)/python -m pip install --quiet --no-deps $(addprefix -e ,$(SRC))
	touch $@

install: $(VENV)/.installed

# `make test`'s and `make lint`'s layer on top: the extras (Ray, Optuna, SB3), pytest and the linter.
# `make demo` runs on the runtime alone.
$(VENV)/.installed-dev: $(VENV)/.installed requirements-extras.txt requirements-dev.txt
	$(BIN)/python -m pip install --quiet -r requirements-dev.txt
	touch $@

install-dev: $(VENV)/.installed-dev

# The venv is the prefix of the ROS wheels' CMake packages and ament index (bresa_interfaces' build).
COLCON = source $(BIN)/activate && cd ros2_ws && AMENT_PREFIX_PATH=$(abspath $(VENV))$${AMENT_PREFIX_PATH:+:$$AMENT_PREFIX_PATH} \
	CMAKE_PREFIX_PATH=$(abspath $(VENV))$${CMAKE_PREFIX_PATH:+:$$CMAKE_PREFIX_PATH} \
	colcon build --base-paths src --event-handlers console_cohesion-
ros2_ws/install/.built: $(VENV)/.interfaces $(shell find $(SRC) $(INTERFACES) -type f -not -path '*/__pycache__/*' -not -path '*.egg-info*' 2>/dev/null)
	$(COLCON) >/dev/null
	touch $@

# The typed messages, loadable from .venv/bin with no workspace sourced: a .pth file puts the generated
# Python package on the venv's path (its libraries find each other by RUNPATH: bresa_interfaces/CMakeLists.txt).
$(VENV)/.interfaces: $(VENV)/.installed $(shell find $(INTERFACES) -type f 2>/dev/null)
	$(COLCON) --packages-select bresa_interfaces >/dev/null
	site=$$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])') \
		&& py=$$($(BIN)/python -c 'import sys; print("python%d.%d" % sys.version_info[:2])') \
		&& echo "$(abspath ros2_ws/install/bresa_interfaces/lib)/$$py/site-packages" > "$$site/bresa_interfaces.pth.tmp" \
		&& mv "$$site/bresa_interfaces.pth.tmp" "$$site/bresa_interfaces.pth"
	touch $@

build: ros2_ws/install/.built

demo: build
	$(BIN)/bresa train --task nav --method bresa --config ros2_ws/src/bresa_agent/config/nav_demo.yaml \
		--seeds $(DEMO_SEEDS) --out $(DEMO_OUT)/bresa --resume
	$(BIN)/bresa train --task nav --method baseline --config ros2_ws/src/bresa_agent/config/nav_demo.yaml \
		--seeds $(DEMO_SEEDS) --out $(DEMO_OUT)/baseline --resume
	$(BIN)/bresa compare $(DEMO_OUT)/bresa $(DEMO_OUT)/baseline

# ruff (ruff.toml: pyflakes, pycodestyle, the import order, mccabe's cap of 15; and the format) and hadolint,
# before the tests (a missing import in a test module fails only that test)
lint: install-dev
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/hadolint docker/Dockerfile

test: build lint
	$(BIN)/python -m pytest

# the fast tier: the tests of the pure modules (conftest.py names them), no process, node or training run
test-fast: install-dev $(VENV)/.interfaces
	$(BIN)/python -m pytest -m fast -q

bench: build
	$(BIN)/bresa bench train --task nav

# the fault catalogue, full counts (docs/faults.md); `make test` runs its --quick form
faults: build
	$(BIN)/bresa faults --out results/faults

# requirements.lock: every version of the runtime, the extras and the dev tools with their dependencies',
# and each file's hashes, resolved on PyPI for Python 3.11 and later on every platform (uv). Install with
# `pip install --require-hashes -r requirements.lock`.
lock: install-dev
	$(BIN)/uv pip compile requirements.txt $(wildcard requirements-build.txt) requirements-dev.txt \
		--generate-hashes --universal --python-version 3.11 --quiet \
		--custom-compile-command "make lock" -o requirements.lock

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log
