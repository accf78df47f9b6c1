# Thin wrapper around CMake. `make check` and `make demo` work on a fresh Debian 12 machine.
BUILD ?= build
JOBS  ?= $(shell nproc)
CMAKE_FLAGS ?=
ASAN_BUILD ?= build-asan
FUZZ_BUILD ?= build-fuzz
FUZZ_SECONDS ?= 20
# The sanitizer stage (docs/notes/issue-10.md): the first report fails the test, as an abort, so
# that it can't be mistaken for a tool's documented exit code 1.
# M2D_SANITIZED=1 lets a slow test pick a smaller configuration under the sanitizers.
SANITIZER_ENV = ASAN_OPTIONS=halt_on_error=1:abort_on_error=1:detect_leaks=1:detect_stack_use_after_return=1 \
                UBSAN_OPTIONS=halt_on_error=1:abort_on_error=1:print_stacktrace=1 M2D_SANITIZED=1 \
                LSAN_OPTIONS=suppressions=$(CURDIR)/fuzz/lsan.supp
ASAN_CTEST_ARGS ?=

.PHONY: all deps configure check check-asan check-fuzz demo clean
all: configure
	cmake --build $(BUILD) -j $(JOBS)

deps:
	@scripts/install-deps.sh

configure: deps
	@[ -f $(BUILD)/CMakeCache.txt ] || cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)

# CI's gate: the release suite, then a short run of every fuzz target. The sanitizer stage is
# `make check-asan` (the whole suite under ASan+UBSan); it is not part of `check` yet because
# its first complete run on a clean clone has not been measured against CI's 30-minute budget
# (docs/notes/issue-10.md).
check: all
	cd $(BUILD) && ctest --output-on-failure -j 2
	$(MAKE) check-fuzz

# The whole suite again under AddressSanitizer + UndefinedBehaviorSanitizer.
check-asan: deps
	@[ -f $(ASAN_BUILD)/CMakeCache.txt ] || cmake -S . -B $(ASAN_BUILD) -DM2D_SANITIZE=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo $(CMAKE_FLAGS)
	cmake --build $(ASAN_BUILD) -j $(JOBS)
	cd $(ASAN_BUILD) && $(SANITIZER_ENV) ctest --output-on-failure -j 2 $(ASAN_CTEST_ARGS)

# A short run of every libFuzzer target (clang) on its seed corpus.
check-fuzz: deps
	@[ -f $(FUZZ_BUILD)/CMakeCache.txt ] || CC=clang CXX=clang++ cmake -S . -B $(FUZZ_BUILD) -DM2D_BUILD_FUZZERS=ON -DM2D_BUILD_TESTS=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo $(CMAKE_FLAGS)
	cmake --build $(FUZZ_BUILD) -j $(JOBS) --target m2d_fuzzers
	scripts/fuzz.sh $(FUZZ_BUILD) $(FUZZ_SECONDS)

demo: all
	scripts/demo.sh $(BUILD)

clean:
	rm -rf $(BUILD) $(ASAN_BUILD) $(FUZZ_BUILD)
