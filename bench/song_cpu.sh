#!/usr/bin/env bash
# CPU work of the whole job, two builds interleaved: m2d-infer on one song at --threads 1 (no
# OpenMP spinning, so user + sys is the work itself), medians of RUNS of user, sys, user + sys,
# wall and page faults (perf stat when present, else /usr/bin/time's minor faults). Comparable
# on a loaded machine where wall-time ratios are not.
#
#   bench/song_cpu.sh BASE_BIN CUR_BIN SONG MODEL LIBRARY [RUNS=5] [-- extra m2d-infer options]
set -euo pipefail
BASE=$1 CUR=$2 SONG=$3 MODEL=$4 LIB=$5
RUNS=${6:-5}
shift $(( $# < 6 ? $# : 6 ))
[ "${1:-}" = "--" ] && shift
EXTRA=("$@")
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
one() {  # label bin
  rm -rf "$WORK/out"
  /usr/bin/time -f "$1 %e %U %S %R" -a -o "$WORK/times" env OMP_WAIT_POLICY=passive "$2/m2d-infer" --model "$MODEL" \
    --library "$LIB" --out-dir "$WORK/out" --threads 1 "${EXTRA[@]}" "$SONG" >/dev/null 2>&1
}
for r in $(seq "$RUNS"); do
  if [ $((r % 2)) -eq 1 ]; then one base "$BASE"; one cur "$CUR"; else one cur "$CUR"; one base "$BASE"; fi
done
/usr/bin/python3 - "$WORK/times" <<'PY'
import statistics as st, sys
rows = {}
for line in open(sys.argv[1]):
    p = line.split()
    rows.setdefault(p[0], []).append(tuple(map(float, p[1:])))
print(f"{'build':<5} {'n':>2} {'wall s':>7} {'user s':>7} {'sys s':>7} {'CPU s':>7} {'faults':>8}")
med = {}
for k in ("base", "cur"):
    r = rows[k]
    m = [st.median(x[i] for x in r) for i in range(4)] + [st.median(x[1] + x[2] for x in r)]
    med[k] = m
    print(f"{k:<5} {len(r):>2} {m[0]:>7.3f} {m[1]:>7.3f} {m[2]:>7.3f} {m[4]:>7.3f} {m[3]:>8.0f}")
print(f"cur / base CPU s = {med['cur'][4] / med['base'][4]:.3f}, user {med['cur'][1] / med['base'][1]:.3f}, "
      f"sys {med['cur'][2] / med['base'][2]:.3f}, page faults {med['cur'][3] / med['base'][3]:.3f}")
PY
