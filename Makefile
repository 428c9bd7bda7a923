# rcfd: the two commands are `make demo` and `make test` (see README.md).
# catkin's Python tools live in Debian's /usr/bin/python3; put /usr/bin ahead of any pyenv shim.
export PATH := /usr/bin:/bin:$(PATH)
export PYTHONNOUSERSITE := 1
unexport PYTHONPATH PYTHONHOME VIRTUAL_ENV
SHELL := /bin/bash

JOBS ?= $(shell nproc)
SANITIZE ?= 0
ifeq ($(SANITIZE),1)
  BUILD_DIR := build-asan
  DEVEL_DIR := devel-asan
  CMAKE_ARGS := -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRCFD_SANITIZE=ON
  export ASAN_OPTIONS := detect_leaks=1:abort_on_error=0:strict_string_checks=1
  export UBSAN_OPTIONS := print_stacktrace=1:halt_on_error=1
else ifneq ($(ARCH),)
  # another instruction set in its own build (make build ARCH=x86-64-v3: the AVX2 code)
  BUILD_DIR := build-$(ARCH)
  DEVEL_DIR := devel-$(ARCH)
  CMAKE_ARGS := -DCMAKE_BUILD_TYPE=Release -DRCFD_ARCH=$(ARCH)
else
  BUILD_DIR := build
  DEVEL_DIR := devel
  CMAKE_ARGS := -DCMAKE_BUILD_TYPE=Release
endif
# CI (CI=true, as .ci/run runs): warnings are errors
ifeq ($(CI),true)
  CMAKE_ARGS += -DRCFD_WERROR=ON
else
  CMAKE_ARGS += -DRCFD_WERROR=OFF
endif
CATKIN := catkin_make --directory $(CURDIR) --build $(BUILD_DIR) -DCATKIN_DEVEL_PREFIX=$(CURDIR)/$(DEVEL_DIR) $(CMAKE_ARGS)
export ROS_HOME := $(CURDIR)/$(BUILD_DIR)/ros_home
RCFD := $(CURDIR)/$(DEVEL_DIR)/lib/rcfd_ros/rcfd

.PHONY: all deps build test demo bench report fuzz stress clean
all: build

deps:
	@bash scripts/deps.sh

# catkin snapshots the environment at configure time; on a fresh clone that is before rcfd_msgs'
# Python messages exist, so the tests' environment (rostopic, rostest) would lack them: configure
# once more when the snapshot misses the devel space's Python path
build: deps
	$(CATKIN) -j$(JOBS)
	@grep -q "PYTHONPATH='$(CURDIR)/$(DEVEL_DIR)/lib/python3/dist-packages" $(BUILD_DIR)/catkin_generated/setup_cached.sh || \
	  $(CATKIN) -j$(JOBS) --force-cmake > $(BUILD_DIR)/reconfigure.log 2>&1 || { tail -n 40 $(BUILD_DIR)/reconfigure.log; exit 1; }

# builds, runs every gtest and rostest, prints `N passed, N failed` last and fails on any failure.
# Tests run two at a time: one Eigen thread each by default (tests that exercise two threads ask
# for them) and passive OpenMP waiting, so concurrent tests do not spin against each other.
test: export OMP_NUM_THREADS = 1
test: export OMP_WAIT_POLICY = passive
test: build
	@rm -rf $(BUILD_DIR)/test_results
	@mkdir -p $(ROS_HOME)
	@echo "[test] running every gtest and rostest (log: $(BUILD_DIR)/run_tests.log)"
	@$(CATKIN) -j$(JOBS) run_tests > $(BUILD_DIR)/run_tests.log 2>&1 || { tail -n 60 $(BUILD_DIR)/run_tests.log; echo "0 passed, 1 failed"; exit 1; }
	@/usr/bin/python3 scripts/check_format.py $(BUILD_DIR)/test_results/format || true
	@grep -E '^\[  (FAILED|PASSED) |^\[ROSTEST\]|^SUMMARY|^ \* RESULT' $(BUILD_DIR)/run_tests.log || true
	@/usr/bin/python3 scripts/test_summary.py $(BUILD_DIR)/test_results

# the main job on the shipped data (grows as the pipeline lands)
demo: build
	@bash scripts/deps.sh
	@bash scripts/demo.sh $(RCFD)

bench: build
	RCFD_BENCH_DEPS=1 bash scripts/deps.sh
	$(RCFD) bench engine

# libFuzzer with ASan and UBSan on every reader of outside input (test/fuzz/README.md):
# FUZZ_SECONDS per target (default 600), FUZZ_TARGETS to choose; report in build-fuzz/fuzz-report.md
FUZZ_SECONDS ?= 600
FUZZ_TARGETS ?= transition_bag raw_log bundle config joint_state
fuzz: build
	@RCFD_FUZZ_DEPS=1 bash scripts/deps.sh
	@cmake -S test/fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DRCFD_DEVEL_DIR=$(CURDIR)/$(DEVEL_DIR) \
	  -DCMAKE_PREFIX_PATH="$(CURDIR)/$(DEVEL_DIR);/usr" > build-fuzz.log 2>&1 || { tail -n 30 build-fuzz.log; exit 1; }
	@cmake --build build-fuzz -j$(JOBS) >> build-fuzz.log 2>&1 || { tail -n 30 build-fuzz.log; exit 1; }
	@bash scripts/fuzz.sh build-fuzz $(FUZZ_SECONDS) $(FUZZ_TARGETS)

# make test STRESS_ROUNDS times in a row beside STRESS_JOBS training jobs (scripts/stress_test.sh);
# report in build/stress/stress-report.md
STRESS_ROUNDS ?= 5
STRESS_JOBS ?= 2
stress:
	@bash scripts/stress_test.sh $(STRESS_ROUNDS) $(STRESS_JOBS)

# every table and plot of docs/results/sweeps from the committed results of sweeps/*.yaml
report: build
	$(RCFD) sweep report sweeps/*.yaml

clean:
	rm -rf build devel build-asan devel-asan build-fuzz build-fuzz.log
