#!/usr/bin/env bash
# Front-end speed: decode + downmix + resample + mel + dB + onset + tempo + beats of a generated
# 3-minute 44.1 kHz stereo 16-bit song (bench/make_song.py), through m2d-analyze with its
# defaults (kaiser_best, 2 threads). m2d-analyze reports each stage's wall and CPU seconds in
# its JSON ("seconds", "cpu_seconds"); this prints the median over RUNS fresh processes of the
# front end's sum, of each stage, and of the whole command (which may include later stages:
# melody, structure, phrases). Usage:
#   bench/frontend_speed.sh [BUILD_DIR=build] [RUNS=7] [THREADS=2] [SECONDS=180]
# On a shared machine the CPU seconds are the stable figure; wall time depends on the load,
# printed first. Servers: OMP_WAIT_POLICY=passive keeps idle OpenMP threads from spinning.
set -euo pipefail
BUILD=${1:-build}
RUNS=${2:-7}
THREADS=${3:-2}
LENGTH=${4:-180}
BIN="$BUILD/bin/m2d-analyze"
[ -x "$BIN" ] || { echo "frontend_speed: $BIN not built (cmake --build $BUILD --target m2d-analyze)" >&2; exit 2; }
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
/usr/bin/python3 "$(dirname "$0")/make_song.py" "$WORK/song.wav" "$LENGTH"

run_set() {  # label, resampler
  local label=$1 resampler=$2
  "$BIN" "$WORK/song.wav" --json "$WORK/o.json" --threads "$THREADS" --resampler "$resampler" >/dev/null  # warm cache
  : > "$WORK/runs.txt"
  for _ in $(seq "$RUNS"); do
    local t0 t1
    t0=$(date +%s.%N)
    "$BIN" "$WORK/song.wav" --json "$WORK/o.json" --threads "$THREADS" --resampler "$resampler" >/dev/null
    t1=$(date +%s.%N)
    /usr/bin/python3 -c "
import json, sys
j = json.load(open('$WORK/o.json'))
w, c = j['seconds'], j['cpu_seconds']
print($t1 - $t0, w['front_end'], c['front_end'], *[w[k] for k in ('load', 'mel', 'mel_db', 'onset', 'beats')],
      *[c[k] for k in ('load', 'mel', 'mel_db', 'onset', 'beats')])" >> "$WORK/runs.txt"
  done
  /usr/bin/python3 - "$label" "$WORK/runs.txt" <<'PY'
import sys, statistics as st
label, path = sys.argv[1], sys.argv[2]
rows = [list(map(float, l.split())) for l in open(path)]
med = [st.median(col) for col in zip(*rows)]
print(f"{label}: {len(rows)} runs, medians: front end {med[1]:.3f} s wall, {med[2]:.3f} s CPU; whole command {med[0]:.3f} s wall")
print(f"  wall  load {med[3]:.3f}  mel {med[4]:.3f}  dB {med[5]:.3f}  onset {med[6]:.3f}  tempo+beats {med[7]:.3f}")
print(f"  CPU   load {med[8]:.3f}  mel {med[9]:.3f}  dB {med[10]:.3f}  onset {med[11]:.3f}  tempo+beats {med[12]:.3f}")
PY
}

echo "machine: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg), threads $THREADS, song ${LENGTH} s 44.1 kHz stereo WAV"
run_set "kaiser_best" kaiser_best
run_set "soxr       " soxr
/usr/bin/time -f "one kaiser_best run: %e s wall, %U s user, %S s sys, %M KB max RSS" \
  "$BIN" "$WORK/song.wav" --json "$WORK/o.json" --threads "$THREADS" >/dev/null
