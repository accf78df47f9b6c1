#!/usr/bin/env bash
# m2d-analyze on a generated 3-minute 44.1 kHz song (bench/make_song.py), everything included
# (front end, melody, structure, phrases), with --beats m2d and --beats librosa interleaved run by
# run, so that both see the same load. Prints the median wall and CPU seconds of the whole
# process per tracker, their ratio, and the median seconds of the beats stage (tracker + meter).
# Usage: bench/beats_speed.sh [BUILD_DIR=build] [RUNS=7] [THREADS=2] [SECONDS=180]
set -euo pipefail
BUILD=${1:-build}
RUNS=${2:-7}
THREADS=${3:-2}
LENGTH=${4:-180}
BIN="$BUILD/bin/m2d-analyze"
[ -x "$BIN" ] || { echo "beats_speed: $BIN not built (cmake --build $BUILD --target m2d-analyze)" >&2; exit 2; }
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
/usr/bin/python3 "$(dirname "$0")/make_song.py" "$WORK/song.wav" "$LENGTH"
"$BIN" "$WORK/song.wav" --json "$WORK/o.json" --threads "$THREADS" >/dev/null  # warm the page cache
: > "$WORK/runs.txt"
for _ in $(seq "$RUNS"); do
  for tracker in m2d librosa; do
    /usr/bin/time -f "%e %U %S" -o "$WORK/t.txt" "$BIN" "$WORK/song.wav" --json "$WORK/o.json" --threads "$THREADS" \
      --beats "$tracker" >/dev/null
    read -r wall user sys < "$WORK/t.txt"
    beats=$(/usr/bin/python3 -c "import json; print(json.load(open('$WORK/o.json'))['seconds']['beats'])")
    echo "$tracker $wall $user $sys $beats" >> "$WORK/runs.txt"
  done
done
/usr/bin/python3 - "$WORK/runs.txt" "$LENGTH" "$THREADS" <<'PY'
import sys, statistics as st
rows = [l.split() for l in open(sys.argv[1])]
med = {}
for tr in ("m2d", "librosa"):
    r = [x for x in rows if x[0] == tr]
    med[tr] = (st.median(float(x[1]) for x in r), st.median(float(x[2]) + float(x[3]) for x in r),
               st.median(float(x[4]) for x in r))
print("m2d-analyze, %s s song, %s threads, median of %d interleaved runs" % (sys.argv[2], sys.argv[3], len(rows) // 2))
print("| tracker | wall s | CPU s | beats stage s |")
print("|---|---|---|---|")
for tr in ("m2d", "librosa"):
    print("| %s | %.3f | %.3f | %.4f |" % (tr, *med[tr]))
print("ratio m2d / librosa: wall %.3f, CPU %.3f" % (med["m2d"][0] / med["librosa"][0], med["m2d"][1] / med["librosa"][1]))
PY
