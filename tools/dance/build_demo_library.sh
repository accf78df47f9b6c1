#!/bin/sh
# Rebuilds the demo dance library (models/demo_library/, format version 2: skeleton + rotations)
# from the raw CMU takes (RAW_DIR, listed in models/demo_library/LICENSE.md) with m2d-library import. A maintainer command: the
# build and the tests never read the raw data.
#
#   tools/dance/build_demo_library.sh BUILD_DIR RAW_DIR [OUT_DIR]
#
# The phrases, their ids, order and beat marks are those of the version 1 library: the beat
# marks come from tools/dance/build_library.py's detector (its --beats-out), given to
# m2d-library import per take with the same trimming (0.5 s each end), frame rate (30 fps),
# salsa rate (60 fps, docs/decisions/006-dance-beat-detector.md) and phrase cutter. Skeleton: the DAZ release's
# 43-joint skeleton of take 60_01 without eyes and fingers (23 joints with the two foot End
# Sites), scaled to a 1.55 m rest height (foot tip to head joint); the Indian (3dsMax) and
# modern (MotionBuilder) takes are retargeted onto it (tools/dance/maps/*.json).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
[ $# -ge 2 ] || { echo "usage: build_demo_library.sh BUILD_DIR RAW_DIR [OUT_DIR]" >&2; exit 2; }
build=$1
raw=$2
out=${3:-$root/models/demo_library}
lib="$build/bin/m2d-library"
[ -x "$lib" ] || { echo "build_demo_library: $lib not found (cmake --build $build --target m2d-library)" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
/usr/bin/python3 "$here/build_library.py" --raw "$raw" --out "$work/v1" --beats-out "$work/beats"
new="$work/library"
drop=""
for j in leftEye rightEye rThumb1 rIndex1 rMid1 rRing1 rPinky1 lThumb1 lIndex1 lMid1 lRing1 lPinky1; do
  drop="$drop --drop-joint $j"
done
lic="CMU Graphics Lab Motion Capture Database terms (LICENSE.md)"
first=1
for f in "$raw"/cmu/salsa/*.bvh.gz; do
  trial=$(basename "$f" | sed 's/_scaled.*//')
  case $trial in 60_*) role=lead ;; *) role=follow ;; esac
  extra=""
  if [ $first = 1 ]; then
    extra="$drop --height 1.55 --skeleton-name cmu-daz-body --library-name m2d-demo"
    first=0
  fi
  # shellcheck disable=SC2086
  "$lib" import "$new" "$f" --id "salsa-$trial" --name "salsa $role $trial" --style salsa --source-fps 60 \
    --beats "$work/beats/salsa-$trial.json" --source "cmu/salsa/$(basename "$f")" --license "$lic" $extra
done
"$lib" import "$new" "$raw/cmu/solo/94_01.bvh.gz" --id indian-94_01 --name "Indian dance 94_01" --style indian \
  --beats "$work/beats/indian-94_01.json" --map "$here/maps/cmu_3dsmax_to_daz.json" --source cmu/solo/94_01.bvh.gz --license "$lic"
"$lib" import "$new" "$raw/cmu/solo/05_20-mb.bvh.gz" --id modern-05_20 --name "modern dance 05_20" --style modern --skip 1 \
  --beats "$work/beats/modern-05_20.json" --map "$here/maps/cmu_motionbuilder_to_daz.json" --source cmu/solo/05_20-mb.bvh.gz \
  --license "$lic"
cp "$root/models/demo_library/LICENSE.md" "$root/models/demo_library/CMU-mocap-terms.md" "$new/"
/usr/bin/python3 - "$new/library.json" <<'PY'
import json, sys
p = sys.argv[1]
d = json.load(open(p))
d["name"] = "m2d demo library (CMU motion capture)"
d["built_by"] = "tools/dance/build_demo_library.sh"
open(p, "w").write(json.dumps(d, indent=1) + "\n")
PY
"$lib" check "$new" >/dev/null
rm -rf "$out.old"
if [ -d "$out" ]; then mv "$out" "$out.old"; fi
mv "$new" "$out"
rm -rf "$out.old"
echo "build_demo_library: $(ls "$out"/clips/*.root.npy | wc -l) phrases in $out" >&2
