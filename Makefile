# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
# Each step is stamped, so a second run with nothing changed reinstalls nothing.
PYTHON ?= python3.11
VENV := .venv
VENV_ABS := $(abspath $(VENV))
VENV_STAMP := $(VENV)/.installed
BUILD_STAMP := ros2_ws/install/.built
SOURCES := $(shell find src -type f -not -path '*/__pycache__/*' -not -name '*.pyc')
IN_WS := bash -c 'source ros2_ws/setup.bash && exec "$$0" "$$@"'
PYTEST_ARGS ?=

.PHONY: all venv build lint test demo clean

all: build

venv: $(VENV_STAMP)
$(VENV_STAMP): requirements.txt constraints.txt tools/ros2
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet -r requirements.txt -c constraints.txt
	@# Our `ros2 run` stand-in, unless a real ros2cli is already on PATH.
	@if PATH="$$(echo "$$PATH" | tr ':' '\n' | grep -vx '$(VENV_ABS)/bin' | paste -sd:)" \
	    command -v ros2 >/dev/null; then \
	  echo "using the ros2 found on PATH"; rm -f $(VENV)/bin/ros2; \
	else \
	  sed '1s|.*|#!$(VENV_ABS)/bin/python|' tools/ros2 > $(VENV)/bin/ros2 && chmod +x $(VENV)/bin/ros2; \
	fi
	touch $@

# What the tests need and make demo does not: the Ray extra (campaign --executor ray) and
# progpy, the reference of the prognosis metrics (requirements-test.txt).
TEST_STAMP := $(VENV)/.test-installed
$(TEST_STAMP): $(VENV_STAMP) requirements-ray.txt requirements-test.txt
	$(VENV)/bin/pip install --quiet -r requirements-ray.txt -r requirements-test.txt \
	  -c constraints.txt
	touch $@

build: $(BUILD_STAMP)
$(BUILD_STAMP): $(VENV_STAMP) $(SOURCES)
	cd ros2_ws && AMENT_PREFIX_PATH=$(VENV_ABS) $(VENV_ABS)/bin/colcon \
	  --log-base log build --base-paths ../src --build-base build --install-base install \
	  --event-handlers console_cohesion- summary+
	@# numba compiles the kernels once here, into the install's cache, anew: its cache knows
	@# a kernel's own file only, and one compiled against a changed callee in another
	@# module crashed (a segmentation fault in the tree backup's greedy policy).
	find ros2_ws/install \( -name '*.nbi' -o -name '*.nbc' \) -delete
	$(IN_WS) python -c 'from c130_ftc_controllers.closed_loop import compile_kernels; compile_kernels()'
	touch $@

# ruff (pyflakes, bugbear, import order: ruff.toml) on everything, mypy on the ROS-free
# cores (mypy.ini); a finding fails make test before any test runs.
lint: $(VENV_STAMP)
	$(VENV)/bin/ruff check . tools/ros2
	$(VENV)/bin/mypy

# The tests in TEST_WORKERS processes (pytest-xdist; most of a graph test is waiting on its
# nodes): each test goes to the next free worker, but the tests that share a module's
# campaign go together (tests/conftest.py). PYTEST_ARGS="-n 0" runs them in this one.
# The 30 slowest tests are listed at the end: where the suite's time goes.
TEST_WORKERS ?= 3
test: lint build $(TEST_STAMP)
	$(IN_WS) python -m pytest -n $(TEST_WORKERS) --dist loadgroup --durations=30 $(PYTEST_ARGS) \
	  src examples tests

# The paper's comparison through the ROS graph: the demo's main job.
DEMO_CONFIGS ?= src/c130_bringup/config/paper.yaml
# Then the campaigns beyond it, all of lockstep conditions, in-process (the same trials as
# through DDS, tested trial for trial: docs/time.md): beyond the paper, the faults beyond
# leaks, the diagnoser in the loop (through DDS these three took 14 of the demo's 25
# minutes, in-process 49 s: docs/performance.md), the time campaign's 83 conditions and the
# wear campaign's 18 (faults that grow, with our prognoser: docs/campaigns.md).
DEMO_IN_PROCESS_CONFIGS ?= src/c130_bringup/config/beyond.yaml \
  src/c130_bringup/config/faults.yaml src/c130_bringup/config/diagnosis.yaml \
  src/c130_bringup/config/time.yaml src/c130_bringup/config/wear.yaml
DEMO_RESULTS ?= results

# The paper's comparison through the ROS graph, then the other campaigns in-process, each
# into $(DEMO_RESULTS)/<config name> (resumed where a part of it has an unchanged identity)
# and evaluated from its bags. Every report is written even when a condition
# failed; the exit status is then non-zero all the same.
demo: build
	@status=0; reports=; \
	for config in $(DEMO_CONFIGS) $(DEMO_IN_PROCESS_CONFIGS); do \
	  transport=dds; case " $(DEMO_IN_PROCESS_CONFIGS) " in *" $$config "*) transport=in-process;; esac; \
	  out=$(DEMO_RESULTS)/$$(basename $$config .yaml); reports="$$reports $$out/report.md"; \
	  $(IN_WS) ros2 run c130_bringup campaign --config $$config --out $$out \
	    --jobs 2 --transport $$transport || status=$$?; \
	  $(IN_WS) ros2 run c130_bringup evaluate --jobs 2 $$out || [ $$status -ne 0 ] || status=1; \
	done; \
	if [ $$status -eq 0 ]; then echo "demo: the reports are$$reports"; \
	else echo "demo: FAILED (exit $$status); what completed is in$$reports" >&2; fi; \
	exit $$status

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log
