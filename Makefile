# dmp_learning: the two contract commands are `make demo` and `make test`; both build ./.venv first.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
BENCH  := .venv-bench
OUT    ?= output

.PHONY: venv demo test test-fast lint bench clean ros2-tools-missing

venv: $(STAMP)

# The real ros2 CLI / launch and control_msgs' FollowJointTrajectory (not on PyPI) come from ../shared/ros2-tools
# when it is beside this clone (CI); a stamp makes a second `make test` skip them.  Without it the package
# still runs and the tests that need them say why they are skipped.
ROS2_TOOLS := ../shared/ros2-tools
ROS2_STAMP := $(VENV)/.ros2-tools
ifneq ($(wildcard $(ROS2_TOOLS)/install.sh),)
venv: $(ROS2_STAMP)
$(ROS2_STAMP): $(STAMP) $(ROS2_TOOLS)/install.sh $(ROS2_TOOLS)/build-control-msgs.sh
	$(ROS2_TOOLS)/install.sh $(VENV)
	$(ROS2_TOOLS)/build-control-msgs.sh $(VENV)
	touch $(ROS2_STAMP)
else
venv: ros2-tools-missing
ros2-tools-missing:
	@echo "note: $(ROS2_TOOLS) not found: no ros2 CLI, launch or control_msgs in $(VENV); the tests that need them are skipped"
endif

# The real ros2_control (controller_manager, mock hardware, joint_trajectory_controller; prebuilt, not on PyPI)
# comes from ../shared/ros2-control in the same way, into $(VENV)/opt/ros2_control_jazzy; the tests that drive
# the real controller skip with the reason without it.  Its spawner needs ros2param, from ros2-tools.
ROS2_CONTROL := ../shared/ros2-control
ROS2_CONTROL_STAMP := $(VENV)/.ros2-control
ifneq ($(wildcard $(ROS2_CONTROL)/install.sh),)
venv: $(ROS2_CONTROL_STAMP)
$(ROS2_CONTROL_STAMP): $(STAMP) $(ROS2_CONTROL)/install.sh $(wildcard $(ROS2_CONTROL)/ros2-control-jazzy.tar.*) \
		| $(if $(wildcard $(ROS2_TOOLS)/install.sh),$(ROS2_STAMP))
	$(ROS2_CONTROL)/install.sh $(VENV)
	touch $(ROS2_CONTROL_STAMP)
endif

# Re-installs only when the package definition changed; otherwise make sees the stamp and does nothing.
$(STAMP): setup.py setup.cfg package.xml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet 'setuptools<80' wheel
	$(PY) -m pip install --quiet --use-pep517 -e '.[all,test]'
	touch $(STAMP)

demo: venv
	$(VENV)/bin/dmp-learning demo

# The tests run in TEST_JOBS processes (pytest-xdist; default: one more than the cores).  Most of them wait on
# the nodes they started, each in a DDS domain and ROS_HOME of its own, and a realtime rollout leaves its cores
# idle while it waits for the arm; one more process than cores fills them.  A test file is the unit handed to
# a process (--dist loadscope; a class inside a file is one too), so a file's module fixtures are built once;
# tests that must share a process belong in one file, and a long file holds up the end of the run.  The wall
# time is printed at the end (CI's log shows it).
TEST_JOBS ?= $(shell echo $$(( $$(nproc) + 1 )))
test: venv
	@start=$$(date +%s); status=0; \
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadscope test || status=$$?; \
	echo "make test: $$(( $$(date +%s) - start )) s wall time for the tests (pytest -n $(TEST_JOBS), $$(nproc) cores)"; \
	exit $$status

# The unit tier alone: no process, no DDS (test/unit/conftest.py refuses both); under a minute.
test-fast: venv
	$(PY) -m pytest -q -n $(TEST_JOBS) test/unit

# The linter with the repository's rules (ruff.toml); `make test` runs it too (test/integration/test_lint.py).
lint: venv
	$(PY) -m ruff check .

# The libraries we compare against are installed only into a separate venv, never as our dependencies.
$(BENCH)/.installed: setup.py setup.cfg package.xml benchmarks/requirements.txt
	test -x $(BENCH)/bin/python || $(PYTHON) -m venv $(BENCH)
	$(BENCH)/bin/python -m pip install --quiet 'setuptools<80' wheel
	$(BENCH)/bin/python -m pip install --quiet --use-pep517 -e . -r benchmarks/requirements.txt
	touch $(BENCH)/.installed

# All speed, load and footprint benchmarks (about 9 minutes; tables printed and written to $(OUT)/bench/*.md).
bench: venv $(BENCH)/.installed
	$(BENCH)/bin/python benchmarks/bench_dmp.py --out $(OUT)/bench
	$(PY) benchmarks/bench_sim.py --out $(OUT)/bench
	$(PY) benchmarks/bench_realtime.py --out $(OUT)/bench
	$(PY) benchmarks/bench_pipeline.py --updates 8 --out $(OUT)/bench
	$(PY) benchmarks/bench_analysis.py --out $(OUT)/bench
	$(PY) benchmarks/bench_footprint.py --out $(OUT)/bench
	$(PY) benchmarks/bench_soak.py --duration 60 --learner --out $(OUT)/bench

clean:
	rm -rf $(VENV) $(BENCH) build install log $(OUT) *.egg-info
