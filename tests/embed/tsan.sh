#!/bin/sh
# test_capi under ThreadSanitizer, in its own build folder (only the test and what it links).
# Contexts run at threads = 1: libgomp is not TSan-instrumented, so the concurrency checked is
# that of std::thread contexts sharing one model. Usage: tests/embed/tsan.sh [BUILD_DIR]
set -eu
b=${1:-build-embed-tsan}
f=-fsanitize=thread
cmake -S . -B "$b" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_FLAGS=$f -DCMAKE_CXX_FLAGS=$f \
  -DCMAKE_EXE_LINKER_FLAGS=$f -DCMAKE_SHARED_LINKER_FLAGS=$f > /dev/null
cmake --build "$b" -j2 --target test_capi
TSAN_OPTIONS="halt_on_error=1" OMP_NUM_THREADS=1 "$b/tests/test_capi"
