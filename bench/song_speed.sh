#!/usr/bin/env bash
# The whole job's speed, this checkout against a previous version built side by side, in one
# interleaved run: m2d-infer on a generated 3-minute 44.1 kHz song and on a batch of 10 generated
# songs (1-5 minutes, 84-150 BPM), a random paper-configuration model (K = 107, fp32), wall and
# CPU time (user + sys), peak RSS; medians over the repeats; the choreographies compared byte for
# byte between the two versions and between 1 and 2 threads; this version's stage table
# (--profile); m2d-server's requests/s at concurrency 2 and 4 (bench/server_load.py) for both.
#
#   bench/song_speed.sh [PREV_REF=753e2e0] [RUNS=5] [BATCH_RUNS=3] [THREADS=2]
#
# PREV_REF is any git ref (the released 0.1.0: its tag); it is exported with `git archive` into
# out/bench/prev-<ref>/ and built there (Release, m2d-infer and m2d-server) once. Inputs are made
# in out/bench/ when missing (git-ignored). This checkout's tools come from build/ (configured
# and built here if needed). PREV_BIN=DIR uses an existing build's bin/ of the previous version
# instead (PREV_LIB=DIR then names its demo library, PREV_ARGS its extra options); SKIP_SERVER=1
# skips the server figures. Results also go to out/bench/song_speed.txt.
set -euo pipefail
PREV_REF=${1:-753e2e0}
RUNS=${2:-5}
BATCH_RUNS=${3:-3}
THREADS=${4:-2}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
WORK="$ROOT/out/bench"
PY=/usr/bin/python3
mkdir -p "$WORK"
log() { echo "song_speed: $*" >&2; }

# ---- builds ----
if [ ! -f "$ROOT/build/CMakeCache.txt" ]; then cmake -S "$ROOT" -B "$ROOT/build" -DCMAKE_BUILD_TYPE=Release >/dev/null; fi
cmake --build "$ROOT/build" -j"$(nproc)" --target m2d-infer m2d-server >/dev/null
CUR="$ROOT/build/bin"
PREV_SHA=$(git -C "$ROOT" rev-parse --short "$PREV_REF")
PREV_DIR="$WORK/prev-$PREV_SHA"
PREV_LIB=${PREV_LIB:-$PREV_DIR/src/models/demo_library}
if [ -n "${PREV_BIN:-}" ]; then
  PREV="$PREV_BIN"
elif [ ! -x "$PREV_DIR/build/bin/m2d-infer" ]; then
  log "building $PREV_REF ($PREV_SHA) in $PREV_DIR"
  rm -rf "$PREV_DIR" && mkdir -p "$PREV_DIR/src"
  git -C "$ROOT" archive "$PREV_SHA" | tar -x -C "$PREV_DIR/src"
  cmake -S "$PREV_DIR/src" -B "$PREV_DIR/build" -DCMAKE_BUILD_TYPE=Release -DM2D_BUILD_TESTS=OFF >/dev/null
  cmake --build "$PREV_DIR/build" -j"$(nproc)" --target m2d-infer m2d-server >/dev/null
fi
PREV=${PREV:-"$PREV_DIR/build/bin"}

# ---- inputs ----
MODEL="$WORK/paper.m2dw"
LIB="$ROOT/models/demo_library"
[ -f "$MODEL" ] || "$PY" "$ROOT/tools/convert.py" --random 1 --config paper --k 107 --transition "$MODEL" >/dev/null
SONG="$WORK/song180.wav"
[ -f "$SONG" ] || "$PY" "$ROOT/bench/make_song.py" "$SONG" 180
mkdir -p "$WORK/batch"
BATCH=()
i=0
for spec in "60 96" "75 150" "90 84" "120 110" "150 128" "180 100" "210 140" "240 90" "270 120" "300 105"; do
  i=$((i + 1))
  set -- $spec
  f="$WORK/batch/song$(printf %02d $i)_${1}s_${2}bpm.wav"
  [ -f "$f" ] || "$PY" "$ROOT/bench/make_song.py" "$f" "$1" "$2" "$i"
  BATCH+=("$f")
done
SHORT="$WORK/song60.wav"
[ -f "$SHORT" ] || "$PY" "$ROOT/bench/make_song.py" "$SHORT" 60 120 3

# ---- timed runs: "label wall user sys maxrss_kb" lines ----
TIMES="$WORK/song_speed.times"
: > "$TIMES"
timed() {  # label, out dir, binary dir, args...
  local label=$1 out=$2 bin=$3
  shift 3
  rm -rf "$out"
  local extra=()
  # This version with the previous one's beats and phrases (--beats librosa; CUR_ARGS overrides),
  # so that both do the same work and their choreographies can be compared.
  [ "$bin" = "$CUR" ] && read -r -a extra <<< "${CUR_ARGS---beats librosa}"
  # PREV_ARGS: options for the previous version (e.g. --beats librosa when it is a later one).
  [ "$bin" = "$PREV" ] && read -r -a extra <<< "${PREV_ARGS-}"
  local lib=$LIB
  # The previous version reads its own library format (0.1.0: version 1, the same 107 phrases).
  [ "$bin" = "$PREV" ] && lib=$PREV_LIB
  /usr/bin/time -f "$label %e %U %S %M" -a -o "$TIMES" "$bin/m2d-infer" --model "$MODEL" --library "$lib" \
    --out-dir "$out" --threads "${T:-$THREADS}" "${extra[@]}" "$@" 2>/dev/null >/dev/null || { log "$label failed"; exit 1; }
}
log "warm-up"
timed warm "$WORK/o-warm" "$PREV" "$SONG"
timed warm "$WORK/o-warm" "$CUR" "$SONG"
log "3-minute song, $RUNS interleaved runs"
for r in $(seq "$RUNS"); do
  if [ $((r % 2)) -eq 1 ]; then
    timed prev-song "$WORK/o-prev-song" "$PREV" "$SONG"; timed cur-song "$WORK/o-cur-song" "$CUR" "$SONG"
  else
    timed cur-song "$WORK/o-cur-song" "$CUR" "$SONG"; timed prev-song "$WORK/o-prev-song" "$PREV" "$SONG"
  fi
done
log "10-song batch, $BATCH_RUNS interleaved runs (this version: songs side by side, and one at a time)"
for r in $(seq "$BATCH_RUNS"); do
  timed prev-batch "$WORK/o-prev-batch" "$PREV" "${BATCH[@]}"
  timed cur-batch "$WORK/o-cur-batch" "$CUR" "${BATCH[@]}"
  timed cur-batch-serial "$WORK/o-cur-batch1" "$CUR" --songs-at-once 1 "${BATCH[@]}"
done
# The same bytes: previous vs this version, 1 vs 2 threads, side by side vs one at a time.
T=1 timed cur-t1 "$WORK/o-cur-t1" "$CUR" "$SONG" "${BATCH[@]}"
SAME=yes
for f in "$SONG" "${BATCH[@]}"; do
  s=$(basename "$f" .wav)
  prev_json="$WORK/o-prev-batch/$s.json"; [ "$f" = "$SONG" ] && prev_json="$WORK/o-prev-song/$s.json"
  cur_json="$WORK/o-cur-batch/$s.json"; [ "$f" = "$SONG" ] && cur_json="$WORK/o-cur-song/$s.json"
  # Against the previous version: the same document but for the fields whose format changed
  # since (choreography version 2 names model and library by id, file and checksum).
  "$PY" - "$cur_json" "$prev_json" <<'PY' || { SAME=no; log "differs: $cur_json $prev_json"; }
import json, sys
def norm(p):
    d = json.load(open(p))
    for k in ("format", "version", "source", "model", "model_id", "library", "warnings"):
        d.pop(k, None)
    return d
sys.exit(0 if norm(sys.argv[1]) == norm(sys.argv[2]) else 1)
PY
  cmp -s "$cur_json" "$WORK/o-cur-t1/$s.json" || { SAME=no; log "differs: $cur_json (1 thread)"; }
  [ "$f" = "$SONG" ] || cmp -s "$cur_json" "$WORK/o-cur-batch1/$s.json" || { SAME=no; log "differs: $cur_json (songs at once)"; }
done
PROFILE=$("$CUR/m2d-infer" --model "$MODEL" --library "$LIB" --out-dir "$WORK/o-prof" --threads "$THREADS" --profile "$SONG" 2>&1 | sed -n '/profile of/,$p')

# ---- server ----
SERVER_LINES=""
if [ "${SKIP_SERVER:-0}" != 1 ] && [ -x "$PREV/m2d-server" ] && [ -x "$CUR/m2d-server" ]; then
  log "m2d-server, concurrency 2 and 4 (60 s song)"
  for side in prev cur; do
    bin=$PREV lib=$PREV_LIB; [ $side = cur ] && bin=$CUR lib=$LIB
    SERVER_LINES+=$("$PY" "$ROOT/bench/server_load.py" "$bin/m2d-server" "$MODEL" "$lib" "$SHORT" --label "$side" \
      --workers 2 --threads 1 --requests 12)$'\n'
  done
fi

# ---- summary ----
"$PY" - "$TIMES" "$THREADS" "$SAME" "$PREV_REF ($PREV_SHA)" "$(git -C "$ROOT" rev-parse --short HEAD)" <<'PY' | tee "$WORK/song_speed.txt"
import statistics as st, sys
path, threads, same, prev, cur = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
rows = {}
for line in open(path):
    p = line.split()
    if len(p) == 5 and p[0] != "warm":
        rows.setdefault(p[0], []).append(tuple(map(float, p[1:])))
cpu = open("/proc/cpuinfo").read()
model = next((l.split(":", 1)[1].strip() for l in cpu.splitlines() if l.startswith("model name")), "?")
print(f"machine: {model}, {cpu.count('processor')} logical CPUs, load average {open('/proc/loadavg').read().split()[0]}; --threads {threads}")
print(f"previous: {prev}; this: {cur}")
def med(label):
    r = rows[label]
    return len(r), *(st.median(x[i] for x in r) for i in range(2)), st.median(x[1] + x[2] for x in r), max(x[3] for x in r)
print(f"{'run':<18} {'n':>2} {'wall s':>8} {'CPU s':>8} {'busy':>6} {'peak RSS MiB':>12}")
for label in ("prev-song", "cur-song", "prev-batch", "cur-batch", "cur-batch-serial"):
    if label not in rows: continue
    n, wall, _, cpu_s, rss = med(label)
    print(f"{label:<18} {n:>2} {wall:>8.3f} {cpu_s:>8.3f} {100 * cpu_s / wall / threads:>5.0f}% {rss / 1024:>12.1f}")
ps, cs = med("prev-song")[1], med("cur-song")[1]
print(f"3-minute song: this / previous wall = {cs / ps:.3f} (target <= 0.45)")
pb, cb, cb1 = med("prev-batch")[1], med("cur-batch")[1], med("cur-batch-serial")[1]
print(f"10-song batch: songs/min previous {600 / pb:.1f}, this {600 / cb:.1f} (side by side), {600 / cb1:.1f} (one at a time); "
      f"ratio {pb / cb:.2f}x (target >= 2); both cores busy {100 * med('cur-batch')[3] / cb / threads:.0f}% (target > 85%)")
print(f"choreography bytes identical (previous vs this, 1 vs 2 threads, side by side vs one at a time): {same}")
PY
echo "$PROFILE" | tee -a "$WORK/song_speed.txt"
[ -z "$SERVER_LINES" ] || printf "%s" "$SERVER_LINES" | tee -a "$WORK/song_speed.txt"
