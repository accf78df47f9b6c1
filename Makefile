# Thin wrapper around CMake. `make check` and `make demo` work on a fresh Debian 12 machine.
BUILD ?= build
JOBS  ?= $(shell nproc)
CMAKE_FLAGS ?=
# ccache (when installed, CMakeLists.txt) hashes paths relative to the checkout, so any clone of the
# same sources reuses the cache.
export CCACHE_BASEDIR ?= $(CURDIR)
# One clang build serves the sanitizer suite and the fuzz targets (docs/decisions/010-sanitizer-build.md):
# ASan+UBSan and libFuzzer's coverage counters on every module, tool and test, libFuzzer's main
# only on fuzz/'s executables; -O1 -gline-tables-only (ASan's usual level; the build is most of
# the stage's time on CI, which has no ccache).
ASAN_BUILD ?= build-san
FUZZ_BUILD ?= $(ASAN_BUILD)
FUZZ_SECONDS ?= 20
SAN_CMAKE_FLAGS = -DM2D_SANITIZE=ON -DM2D_BUILD_FUZZERS=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
                  "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only -DNDEBUG" \
                  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only -DNDEBUG"
# The sanitizer stage (docs/decisions/010-sanitizer-build.md): the first report fails the test, as an abort, so
# that it can't be mistaken for a tool's documented exit code 1.
# M2D_SANITIZED=1 lets a slow test pick a smaller configuration under the sanitizers.
SANITIZER_ENV = ASAN_OPTIONS=halt_on_error=1:abort_on_error=1:detect_leaks=1:detect_stack_use_after_return=1 \
                UBSAN_OPTIONS=halt_on_error=1:abort_on_error=1:print_stacktrace=1 M2D_SANITIZED=1 \
                LSAN_OPTIONS=suppressions=$(CURDIR)/fuzz/lsan.supp
ASAN_CTEST_ARGS ?=
san_configure = @[ -f $(1)/CMakeCache.txt ] || CC=clang CXX=clang++ cmake -S . -B $(1) $(SAN_CMAKE_FLAGS) $(CMAKE_FLAGS)

.PHONY: all deps configure check check-asan check-fuzz demo clean
all: configure
	cmake --build $(BUILD) -j $(JOBS)

deps:
	@scripts/install-deps.sh

configure: deps
	@[ -f $(BUILD)/CMakeCache.txt ] || cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)

# CI's gate: the release suite, the whole suite again under ASan+UBSan, then a short run of every
# fuzz target (from the same sanitizer build).
check: all
	cd $(BUILD) && ctest --output-on-failure -j 2
	$(MAKE) check-asan
	$(MAKE) check-fuzz

# The whole suite under AddressSanitizer + UndefinedBehaviorSanitizer. Builds what ctest runs
# (all: tests, tools, libm2d.so, the server) and the fuzz targets, in one go.
check-asan: deps
	$(call san_configure,$(ASAN_BUILD))
	cmake --build $(ASAN_BUILD) -j $(JOBS) --target all m2d_fuzzers
	cd $(ASAN_BUILD) && $(SANITIZER_ENV) ctest --output-on-failure -j 2 $(ASAN_CTEST_ARGS)

# A short run of every libFuzzer target (clang) on its seed corpus.
check-fuzz: deps
	$(call san_configure,$(FUZZ_BUILD))
	cmake --build $(FUZZ_BUILD) -j $(JOBS) --target m2d_fuzzers
	scripts/fuzz.sh $(FUZZ_BUILD) $(FUZZ_SECONDS)

demo: all
	scripts/demo.sh $(BUILD)

clean:
	rm -rf $(BUILD) $(ASAN_BUILD) $(FUZZ_BUILD)
