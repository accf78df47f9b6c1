#!/usr/bin/env bash
# Runs every libFuzzer target of a fuzz build for N seconds each, one after another, and prints
# executions and coverage per target. Usage: scripts/fuzz.sh [BUILD_DIR] [SECONDS] [TARGET...]
#   BUILD_DIR  a build configured with CC=clang CXX=clang++ -DM2D_BUILD_FUZZERS=ON (default build-san,
#              the sanitizer build of `make check-asan`, which holds the fuzz targets too)
#   SECONDS    per target (default 20; 600 for a long campaign)
#   TARGET     e.g. npy weight_file (default: every BUILD_DIR/fuzz/fuzz_* executable)
# The committed seeds in fuzz/corpus/<target>/ are only read; what a run discovers goes to
# BUILD_DIR/fuzz-corpus/<target>/ (kept between runs), crashes to BUILD_DIR/fuzz-artifacts/.
# Exit status: 0 when every target ran clean, 1 when one found a crash, leak, timeout or a
# sanitizer report (the reproducer's path is printed).
set -uo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-build-san}
seconds=${2:-20}
shift 2 2>/dev/null || shift $#
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  for exe in "$build"/fuzz/fuzz_*; do
    [ -x "$exe" ] && targets+=("$(basename "$exe" | sed 's/^fuzz_//')")
  done
fi
if [ ${#targets[@]} -eq 0 ]; then
  echo "fuzz.sh: no fuzz targets in $build/fuzz (configure with CC=clang CXX=clang++ -DM2D_BUILD_FUZZERS=ON and build m2d_fuzzers)" >&2
  exit 2
fi

# Single-threaded OpenMP: libFuzzer runs one input at a time and ASan is faster without threads.
export OMP_NUM_THREADS=1
export ASAN_OPTIONS=${ASAN_OPTIONS:-halt_on_error=1:abort_on_error=1:detect_leaks=1:allocator_may_return_null=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
# Leaks in system codecs (fuzz/lsan.supp says which and why) are not m2d's.
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$root/fuzz/lsan.supp}
mkdir -p "$build/fuzz-artifacts"
status=0
printf '%-14s %10s %8s %8s %8s %8s  %s\n' target seconds execs exec/s cov ft result
for t in "${targets[@]}"; do
  exe="$build/fuzz/fuzz_$t"
  seeds="$root/fuzz/corpus/$t"
  work="$build/fuzz-corpus/$t"
  log="$build/fuzz-artifacts/$t.log"
  if [ ! -x "$exe" ]; then echo "fuzz.sh: $exe is not built" >&2; status=1; continue; fi
  mkdir -p "$work"
  dict=()
  [ -f "$root/fuzz/$t.dict" ] && dict=(-dict="$root/fuzz/$t.dict")
  # -rss_limit_mb: a parser that allocates what a header promises, not what the file holds, is a
  # finding. -timeout: one input may take at most 10 s (the audio target decodes and analyses).
  "$exe" -max_total_time="$seconds" -print_final_stats=1 -rss_limit_mb=2048 -timeout=10 \
    -artifact_prefix="$build/fuzz-artifacts/$t-" "${dict[@]}" "$work" "$seeds" >"$log" 2>&1
  rc=$?
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  last=$(grep -E '^#[0-9]+' "$log" | tail -1)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  if [ $rc -eq 0 ]; then result=clean; else
    result="FAILED (rc $rc; log $log; $(grep -m1 -E 'ERROR|runtime error|Test unit written' "$log" | cut -c1-160))"
    status=1
  fi
  printf '%-14s %10s %8s %8s %8s %8s  %s\n' "$t" "$seconds" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${ft:-?}" "$result"
done
exit $status
