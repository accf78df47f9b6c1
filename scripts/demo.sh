#!/usr/bin/env bash
# `make demo`: the main job on the bundled demo clip. Usage: scripts/demo.sh BUILD_DIR
set -euo pipefail
build=${1:-build}
out=out/demo
mkdir -p "$out"
if [ -x "$build/bin/m2d-infer" ] && [ -f models/demo.m2dw ]; then
  "$build/bin/m2d-infer" --out-dir "$out" --plot "$out/librosa_fishin.svg" --html "$out/librosa_fishin.html" examples/librosa_fishin.ogg
  echo "demo: choreography $out/librosa_fishin.json, timeline $out/librosa_fishin.svg, viewer $out/librosa_fishin.html"
elif [ -x "$build/bin/m2d-analyze" ]; then
  "$build/bin/m2d-analyze" examples/librosa_fishin.ogg --json "$out/librosa_fishin.analysis.json"
  echo "demo: analysis written to $out/librosa_fishin.analysis.json (the demo model is not bundled yet)"
else
  echo "demo: nothing to run yet: the build has neither m2d-infer with a demo model nor m2d-analyze" >&2
  exit 1
fi
