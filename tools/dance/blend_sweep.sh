#!/bin/sh
# Beat coverage / hit rate of the assembly for crossfade lengths and placements (m2d-eval
# --blend, --blend-after) on the same choreographies: the measurement behind
# docs/decisions/012-crossfade-before-the-beat.md.
#
#   tools/dance/blend_sweep.sh SONG...
#
# Needs build/bin/m2d-infer and m2d-eval (cmake --build build --target m2d-infer m2d-eval).
# Deterministic. Prints one Markdown table: per setting, each song's dance beats / hits
# (dance beats within 0.1 s of a music beat), and the totals.
set -eu
here=$(cd "$(dirname "$0")/../.." && pwd)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
names=""
for song in "$@"; do
  name=$(basename "$song" | sed 's/\.[^.]*$//')
  "$here/build/bin/m2d-infer" --out-dir "$out" "$song" >/dev/null 2>&1
  names="$names $name"
done
for blend in 0.1 0.15 0.2 0.25 0.3; do
  for after in 0 0.5 1; do
    for name in $names; do
      "$here/build/bin/m2d-eval" --choreography "$out/$name.json" --random-trials 1 --fixed-blend --blend "$blend" --blend-after "$after" \
        > "$out/$name.$blend.$after.json"
    done
  done
done
/usr/bin/python3 - "$out" $names <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
names = sys.argv[2:]
print("| blend (s) | after | " + " | ".join(f"{n} beats / hits" for n in names) + " | total beats / hits |")
print("|---|---|" + "---|" * (len(names) + 1))
for blend in ("0.1", "0.15", "0.2", "0.25", "0.3"):
    for after in ("0", "0.5", "1"):
        cells, tb, th = [], 0, 0
        for n in names:
            j = json.load(open(out / f"{n}.{blend}.{after}.json"))
            b = j["dance_beats"]; h = round(j["beat_hit_rate"] * b)
            cells.append(f"{b} / {h}"); tb += b; th += h
        print(f"| {blend} | {after} | " + " | ".join(cells) + f" | {tb} / {th} |")
PY
