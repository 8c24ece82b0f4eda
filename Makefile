# hipcal_ros — set-up, demo and tests. `make demo` and `make test` set everything up first.
PYTHON ?= python3.11
VENV   := .venv
VPY    := $(VENV)/bin/python
BUILD  := build
STAMPS := $(VENV)/.stamps
MSG_SOURCES := $(wildcard msg_defs/msg/*.msg msg_defs/srv/*.srv) msg_defs/CMakeLists.txt msg_defs/package.xml
PKG_SOURCES := setup.py package.xml hipcal_ros/nodes/registry.py hipcal_ros/framework/registry.py $(wildcard hipcal_ros/calibrations/*/plugin.py)

# Keep DDS on this machine unless the caller chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: setup demo test test-fast lint bench bags lock clean distclean

setup: $(STAMPS)/package

$(STAMPS)/deps: requirements.lock tools/fix_ros_wheel_paths.py
	@command -v $(PYTHON) >/dev/null || { echo "make setup: $(PYTHON) not found (set PYTHON=...)"; exit 1; }
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --disable-pip-version-check pip==25.3 setuptools==80.9.0
	$(VPY) -m pip install --quiet --disable-pip-version-check -r requirements.lock
	$(VPY) tools/fix_ros_wheel_paths.py $(VENV)
	@mkdir -p $(STAMPS) && touch $@

$(STAMPS)/msgs: $(STAMPS)/deps $(MSG_SOURCES)
	rm -rf $(BUILD)/msgs && mkdir -p $(BUILD)
	PATH="$(CURDIR)/$(VENV)/bin:$$PATH" CMAKE_PREFIX_PATH="$(CURDIR)/$(VENV)" AMENT_PREFIX_PATH="$(CURDIR)/$(VENV)" \
	  $(VENV)/bin/cmake -S msg_defs -B $(BUILD)/msgs -G Ninja -DCMAKE_INSTALL_PREFIX="$(CURDIR)/$(VENV)" \
	  -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$(CURDIR)/$(VPY)" --log-level=WARNING > $(BUILD)/msgs.log 2>&1 \
	  || { tail -40 $(BUILD)/msgs.log; exit 1; }
	PATH="$(CURDIR)/$(VENV)/bin:$$PATH" $(VENV)/bin/cmake --build $(BUILD)/msgs --target install >> $(BUILD)/msgs.log 2>&1 \
	  || { tail -40 $(BUILD)/msgs.log; exit 1; }
	$(VPY) -c "import hipcal_msgs.msg, hipcal_msgs.srv"
	@touch $@

$(STAMPS)/package: $(STAMPS)/msgs $(PKG_SOURCES)
	$(VPY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@touch $@

demo: setup
	$(VENV)/bin/hipcal demo --out out/demo

test: setup
	$(VPY) -m pytest -q -n 4 --dist loadfile tests

# ruff and mypy as configured in pyproject.toml (tests/unit/test_static_checks.py runs them too)
lint: setup
	$(VENV)/bin/ruff check hipcal_ros tests bench tools
	$(VENV)/bin/mypy

# without the tests marked slow (pytest.ini): for a quick check while working; CI runs `make test`
test-fast: setup
	$(VPY) -m pytest -q -n 4 --dist loadfile -m "not slow" tests

bench: setup
	$(VPY) bench/run_all.py

# The 2-orbit sample bag (raw + truth tables; the truth series are not kept in git).
SAMPLE_ARGS := --days 0.9 --seed 1
bags: setup
	rm -rf bags/sample
	$(VENV)/bin/hipcal simulate $(SAMPLE_ARGS) --out bags/sample --quiet

lock:
	$(VPY) tools/write_lock.py > requirements.lock

clean:
	rm -rf $(BUILD) out .pytest_cache

distclean: clean
	rm -rf $(VENV)
