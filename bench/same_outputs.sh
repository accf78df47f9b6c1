#!/usr/bin/env bash
# Checks that two builds write the same bytes: for every audio file in a folder, the
# `m2d-analyze --json` document (but for its timing fields) and the `--phrase-tensors` array, and the choreography JSON of
# `m2d-infer`, with `--beats librosa` and `--beats m2d`, at `--threads 1` and `2`, songs one at a
# time and side by side (one `m2d-infer` run over all files). Exit 1 and the differing files
# named on stderr when anything differs.
#
#   bench/same_outputs.sh BASE_BIN CUR_BIN AUDIO_DIR [MODEL=models/demo.m2dw] [LIBRARY=models/demo_library]
set -euo pipefail
BASE=$1 CUR=$2 DIR=$3
ROOT=$(cd "$(dirname "$0")/.." && pwd)
MODEL=${4:-$ROOT/models/demo.m2dw}
LIB=${5:-$ROOT/models/demo_library}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
mapfile -t SONGS < <(find "$DIR" -maxdepth 1 -type f \( -name '*.wav' -o -name '*.flac' -o -name '*.ogg' -o -name '*.mp3' \) | sort)
[ ${#SONGS[@]} -gt 0 ] || { echo "same_outputs: no audio in $DIR" >&2; exit 2; }
SAME=yes
for beats in librosa m2d; do
  for t in 1 2; do
    for v in base cur; do
      bin=$BASE; [ $v = cur ] && bin=$CUR
      o="$WORK/$v-$beats-$t"
      mkdir -p "$o/analyze"
      for f in "${SONGS[@]}"; do
        s=$(basename "${f%.*}")
        "$bin/m2d-analyze" --beats "$beats" --threads "$t" --json "$o/analyze/$s.json" \
          --phrase-tensors "$o/analyze/$s.npy" "$f" >/dev/null 2>"$o/analyze/$s.err" || echo "failed" >> "$o/analyze/$s.err"
      done
      "$bin/m2d-infer" --model "$MODEL" --library "$LIB" --beats "$beats" --threads "$t" \
        --out-dir "$o/infer" "${SONGS[@]}" >/dev/null 2>&1 || true
      "$bin/m2d-infer" --model "$MODEL" --library "$LIB" --beats "$beats" --threads "$t" --songs-at-once 1 \
        --out-dir "$o/infer1" "${SONGS[@]}" >/dev/null 2>&1 || true
    done
    # The analysis documents but for their timing fields (seconds, cpu_seconds).
    for v in base cur; do
      for j in "$WORK/$v-$beats-$t"/analyze/*.json; do
        /usr/bin/python3 -c 'import json, sys
d = json.load(open(sys.argv[1])); d.pop("seconds", None); d.pop("cpu_seconds", None)
open(sys.argv[1], "w").write(json.dumps(d, sort_keys=True))' "$j"
      done
    done
    for sub in analyze infer infer1; do
      if ! diff -rq "$WORK/base-$beats-$t/$sub" "$WORK/cur-$beats-$t/$sub" >&2; then SAME=no; fi
    done
    diff -rq "$WORK/cur-$beats-$t/infer" "$WORK/cur-$beats-$t/infer1" >&2 || SAME=no
  done
  diff -rq "$WORK/cur-$beats-1/infer" "$WORK/cur-$beats-2/infer" >&2 || SAME=no
done
n=$(find "$WORK" -name '*.json' | wc -l)
echo "same_outputs: ${#SONGS[@]} songs, $n JSON documents compared: same=$SAME"
[ $SAME = yes ]
