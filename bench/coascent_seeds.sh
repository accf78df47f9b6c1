#!/usr/bin/env bash
# The co-ascent simulation over seeds (issue 6): one JSON line per seed, then a table and the
# mean gain. Usage: bench/coascent_seeds.sh [BIN_DIR=build/bin] [SEEDS="1 2 ... 10"] [extra m2d-coascent options]
set -euo pipefail
BIN=${1:-build/bin}
shift || true
SEEDS=${SEEDS:-"1 2 3 4 5 6 7 8 9 10"}
out=$(mktemp)
trap 'rm -f "$out"' EXIT
for s in $SEEDS; do
  line=$("$BIN/m2d-coascent" --simulate "$s" --threads "${THREADS:-1}" "$@")
  echo "seed $s $line" | tee -a "$out" >&2
done
/usr/bin/python3 - "$out" <<'PY'
import json, sys
rows = []
for line in open(sys.argv[1]):
    _, seed, js = line.split(" ", 2)
    rows.append((int(seed), json.loads(js)))
print("| seed | supervised | co-ascent | gain (points) | rounds | stop |")
print("|---:|---:|---:|---:|---:|---|")
gains = []
for seed, r in rows:
    g = 100 * (r["coascent_acc"] - r["supervised_acc"])
    gains.append(g)
    print(f"| {seed} | {100*r['supervised_acc']:.1f} | {100*r['coascent_acc']:.1f} | {g:+.1f} | {r['rounds']} | {r['stop_reason']} |")
print(f"\nmean gain {sum(gains)/len(gains):+.2f} points, worst {min(gains):+.2f}, best {max(gains):+.2f} over {len(gains)} seeds")
PY
