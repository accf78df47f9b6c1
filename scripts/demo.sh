#!/usr/bin/env bash
# `make demo`: the main job on the bundled demo clip with the bundled demo model and dance library
# (docs/demo.md). Usage: scripts/demo.sh BUILD_DIR
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
out=out/demo
song=librosa_fishin
if [ ! -x "$build/bin/m2d-infer" ]; then
  echo "demo: $build/bin/m2d-infer is missing; run 'make' first" >&2
  exit 1
fi
if [ ! -f models/demo.m2dw ]; then
  echo "demo: models/demo.m2dw is missing; rebuild it with tools/train/build_demo.sh CORPUS_DIR $build" >&2
  exit 1
fi
mkdir -p "$out"
# No --model/--library: m2d-infer finds models/demo.m2dw and models/demo_library from its own path.
"$build/bin/m2d-infer" --out-dir "$out" --motion --plot "$out/$song.svg" --html "$out/$song.html" "examples/$song.ogg"
echo "demo: choreography $out/$song.json"
echo "demo: timeline     $out/$song.svg"
echo "demo: viewer       $out/$song.html (open it in a browser: the 3D dancer)"
echo "demo: animation    $out/$song.glb (glTF 2.0: Blender, Godot, Unity; docs/demo.md) and $out/$song.bvh"
