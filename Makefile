# Thin wrapper around CMake. `make check` and `make demo` work on a fresh Debian 12 machine.
BUILD ?= build
JOBS  ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all deps configure check demo clean
all: configure
	cmake --build $(BUILD) -j $(JOBS)

deps:
	@scripts/install-deps.sh

configure: deps
	@[ -f $(BUILD)/CMakeCache.txt ] || cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)

check: all
	cd $(BUILD) && ctest --output-on-failure -j 2

demo: all
	scripts/demo.sh $(BUILD)

clean:
	rm -rf $(BUILD)
