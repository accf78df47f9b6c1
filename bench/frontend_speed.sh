#!/usr/bin/env bash
# Front-end speed: decode + resample + mel + onset + tempo + beats of a generated 3-minute
# 44.1 kHz stereo song (bench/make_song.py), through m2d-analyze with its defaults (kaiser_best),
# median of RUNS runs (default 7), also with --resampler soxr. Usage:
#   bench/frontend_speed.sh [BUILD_DIR=build] [RUNS=7] [THREADS=2]
# Servers: OMP_WAIT_POLICY=passive keeps idle OpenMP threads from spinning between stages.
set -euo pipefail
BUILD=${1:-build}
RUNS=${2:-7}
THREADS=${3:-2}
BIN="$BUILD/bin/m2d-analyze"
[ -x "$BIN" ] || { echo "frontend_speed: $BIN not built (cmake --build $BUILD --target m2d-analyze)" >&2; exit 2; }
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
/usr/bin/python3 "$(dirname "$0")/make_song.py" "$WORK/song.wav" 180
if command -v flac >/dev/null; then flac -s -5 -o "$WORK/song.flac" "$WORK/song.wav"; fi

time_one() {  # prints wall seconds of one run
  local t0 t1
  t0=$(date +%s.%N)
  "$@" >/dev/null
  t1=$(date +%s.%N)
  echo "$t1 - $t0" | bc -l
}

bench() {  # label, then the command
  local label=$1; shift
  local times=()
  "$@" >/dev/null  # warm the page cache
  for _ in $(seq "$RUNS"); do times+=("$(time_one "$@")"); done
  printf '%s\n' "${times[@]}" | sort -g | awk -v l="$label" '{a[NR]=$1} END {printf "%-34s median %.3f s  min %.3f s  max %.3f s  (%d runs)\n", l, a[int((NR+1)/2)], a[1], a[NR], NR}'
}

echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), threads $THREADS"
bench "wav  kaiser_best" "$BIN" "$WORK/song.wav" --json "$WORK/o.json" --threads "$THREADS"
bench "wav  soxr" "$BIN" "$WORK/song.wav" --json "$WORK/o.json" --threads "$THREADS" --resampler soxr
if [ -f "$WORK/song.flac" ]; then
  bench "flac kaiser_best" "$BIN" "$WORK/song.flac" --json "$WORK/o.json" --threads "$THREADS"
fi
/usr/bin/time -f "one wav kaiser_best run: %e s wall, %U s user, %S s sys, %M KB max RSS" \
  "$BIN" "$WORK/song.wav" --json "$WORK/o.json" --threads "$THREADS"
