#!/bin/sh
# Beat coverage / hit rate and boundary continuity of the skeletal assembly (this checkout, its
# version 2 demo library) against a baseline build's assembly (another checkout, e.g. main with
# the version 1 library), on the same choreographies.
#
#   tools/dance/compare_assembly.sh BASE_CHECKOUT SONG...
#
# Needs build/bin/m2d-infer and m2d-eval here and in BASE_CHECKOUT (cmake --build build --target
# m2d-infer m2d-eval). The choreography is made once, with this checkout's m2d-infer; both
# m2d-eval runs assemble it with their own code and library. Prints two Markdown tables.
set -eu
base=$1
shift
here=$(cd "$(dirname "$0")/../.." && pwd)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for song in "$@"; do
  name=$(basename "$song" | sed 's/\.[^.]*$//')
  "$here/build/bin/m2d-infer" --out-dir "$out" "$song" >/dev/null 2>&1
  "$here/build/bin/m2d-eval" --choreography "$out/$name.json" > "$out/$name.new.json"
  # A baseline that reads only version 1 choreographies (m2d 0.1) gets the same phrases, beats
  # and dances in that version's fields.
  /usr/bin/python3 - "$out/$name.json" "$out/$name.v1.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
if c.get("version") == 2:
    c["version"] = 1
    c["model_id"] = c["model"]["id"]
    c["model"] = c["model"]["file"]
    c["library"] = c["library"]["file"]
json.dump(c, open(sys.argv[2], "w"))
PY
  "$base/build/bin/m2d-eval" --choreography "$out/$name.json" --library "$base/models/demo_library" > "$out/$name.base.json" 2>/dev/null ||
    "$base/build/bin/m2d-eval" --choreography "$out/$name.v1.json" --library "$base/models/demo_library" > "$out/$name.base.json"
done
/usr/bin/python3 - "$out" "$@" <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
names = [pathlib.Path(s).stem for s in sys.argv[2:]]
print("| song | music beats | coverage base | coverage new | hit rate base | hit rate new | align base | align new |")
print("|---|---|---|---|---|---|---|---|")
for n in names:
    b = json.load(open(out / f"{n}.base.json")); a = json.load(open(out / f"{n}.new.json"))
    print(f"| {n} | {a['music_beats']} | {b['beat_coverage']:.3f} | {a['beat_coverage']:.3f} | {b['beat_hit_rate']:.3f} | "
          f"{a['beat_hit_rate']:.3f} | {b['beat_align_score']:.3f} | {a['beat_align_score']:.3f} |")
print()
print("| song | boundaries | root jump at boundaries max (m/s) | clips' root step p99 (m/s) | unaligned max (m/s) | "
      "velocity jump at boundaries p50 / max | inside clips p50 / p99 | foot skate: mean contact speed assembly / clips (m/s) | pass |")
print("|---|---|---|---|---|---|---|---|---|")
for n in names:
    m = json.load(open(out / f"{n}.new.json"))["motion"]
    ab, ic, un = m["at_boundaries"], m["inside_clips"], m["unaligned_at_boundaries"]
    fs = m["foot_skate"]
    print(f"| {n} | {m['boundaries']} | {ab['root_jump']['max']:.3f} | {ic['root_jump']['p99']:.3f} | {un['root_jump']['max']:.3f} | "
          f"{ab['velocity_jump']['p50']:.3f} / {ab['velocity_jump']['max']:.3f} | {ic['velocity_jump']['p50']:.3f} / "
          f"{ic['velocity_jump']['p99']:.3f} | {fs['assembly']['mean_contact_speed']:.3f} / {fs['clips']['mean_contact_speed']:.3f} | "
          f"{'yes' if m['boundary_root_jump_within_clip_p99'] else 'NO'} |")
PY
