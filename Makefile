# Two commands do everything on a fresh Debian 12 machine:
#   make demo   runs the demo design study and its report (builds first, installs dependencies if needed)
#   make test   builds everything and runs the whole test suite (ctest)
.PHONY: deps build test demo bench bench-scenes clean

PACKAGES := cmake g++ make pkg-config libopenmpi-dev openmpi-bin libeigen3-dev \
            libhdf5-openmpi-dev libsqlite3-dev libcli11-dev libfmt-dev libgtest-dev \
            libtomlplusplus-dev gnuplot-nox hdf5-tools sqlite3 slurm-wlm munge bc \
            paraview python3-paraview xvfb xauth
BUILD ?= build
JOBS ?= $(shell nproc)
DEMO_DESIGN ?= quick
# Open MPI refuses to run as root without --allow-run-as-root.
MPIRUN := mpirun $(if $(filter 0,$(shell id -u)),--allow-run-as-root,)

deps:
	@missing=$$(for p in $(PACKAGES); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q 'install ok installed' || echo $$p; done); \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ]; then \
	  echo "make deps: installing $$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	else \
	  echo "make deps: missing packages; run:"; \
	  echo "  sudo apt-get update && sudo apt-get install -y $$missing"; exit 1; \
	fi

$(BUILD)/CMakeCache.txt: CMakeLists.txt | deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release

build: deps $(BUILD)/CMakeCache.txt
	cmake --build $(BUILD) -j$(JOBS)

# Test processes run one thread each and two at a time on this 2-core machine.
test: build
	cd $(BUILD) && OMP_NUM_THREADS=1 ctest --output-on-failure -j$(JOBS) --timeout 1500

# The demo study (designs/quick.toml): baffle height on a scaled-down flume, 4 baffle cases
# in the 3D strip and their plane-strain companion, 2 at a time on 2 cores (about 400 s of CPU
# in all, so about 4 minutes on 2 idle cores), recorded in results/results.db, then its report.
# A second `make demo` skips the finished cases and only rewrites the report.
# `make demo DEMO_DESIGN=collapse-friction` runs the 1-minute column-collapse study instead.
demo: build
	$(BUILD)/study/study run $(DEMO_DESIGN)
	$(BUILD)/study/study report $(DEMO_DESIGN)
	@echo "--- reports/$(DEMO_DESIGN).md (plots in reports/plots/)"
	@sed -n '/^## Cases/,/^## Baffles/p' reports/$(DEMO_DESIGN).md | head -n -1

bench: deps
	cmake -S . -B build-bench -DCMAKE_BUILD_TYPE=Release -DSPH_NATIVE=ON > /dev/null
	cmake --build build-bench -j$(JOBS) --target bench bench_mpi
	./build-bench/tests/bench/bench
	OMP_NUM_THREADS=1 $(MPIRUN) -np 1 ./build-bench/tests/bench/bench_mpi
	OMP_NUM_THREADS=1 $(MPIRUN) -np 2 ./build-bench/tests/bench/bench_mpi
	OMP_NUM_THREADS=2 $(MPIRUN) -np 1 --bind-to none ./build-bench/tests/bench/bench_mpi

# Wall time of each shipped flume scene at dx = 10 mm, reduced and full, over its first 0.2 s
# (16 minutes on 2 cores; T=... sets the window). Figures: docs/performance.md.
bench-scenes: deps
	cmake -S . -B build-bench -DCMAKE_BUILD_TYPE=Release -DSPH_NATIVE=ON > /dev/null
	cmake --build build-bench -j$(JOBS) --target sph
	tests/bench/scenes.sh

clean:
	rm -rf $(BUILD) build-bench
