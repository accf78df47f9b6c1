#!/bin/sh
# E+P per phrase, fp32 against int8, alternating runs of m2d-bench on one thread with the thread's
# CPU clock (docs/benchmarks.md, "Precision"):
#   bench/int8_speed.sh FP32.m2dw CALIBRATION.npy [RUNS=7] [BIN=build/bin]
# FP32.m2dw: e.g. a random paper model (tools/convert.py --random 1, then m2d-convert
# strip-decoders); CALIBRATION.npy: phrases (m2d-analyze --phrase-tensors). Quantises the model
# once, then RUNS pairs of `m2d-bench --filter 'graph/EP/bs(1|8)$' --threads 1 --cpu-clock`, and
# prints the medians and the ratio per case with the range of the pairs' ratios.
set -eu
fp32=$1 calibration=$2 runs=${3:-7} bin=${4:-build/bin}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin/m2d-convert" quantize "$fp32" "$tmp/int8.m2dw" --calibration "$calibration" > "$tmp/quantize.txt"
i=0
while [ "$i" -lt "$runs" ]; do
  "$bin/m2d-bench" --model "$fp32" --threads 1 --cpu-clock --repeat 5 --json --filter 'graph/EP/bs(1|8)$' > "$tmp/fp32.$i.json"
  "$bin/m2d-bench" --model "$tmp/int8.m2dw" --precision int8 --threads 1 --cpu-clock --repeat 5 --json \
    --filter 'graph/EP/bs(1|8)$' > "$tmp/int8.$i.json"
  i=$((i + 1))
done
/usr/bin/python3 - "$tmp" "$runs" <<'PY'
import json, statistics, sys
tmp, runs = sys.argv[1], int(sys.argv[2])
ms = {}
for p in ("fp32", "int8"):
    for i in range(runs):
        for e in json.load(open(f"{tmp}/{p}.{i}.json")):
            if e["name"].startswith("graph/"):
                ms.setdefault((p, e["name"]), []).append(e["ms"])
print("| case | fp32 | int8 | int8 / fp32 | per pair |")
print("|---|---|---|---|---|")
for case in ("graph/EP/bs1", "graph/EP/bs8"):
    a, b = ms[("fp32", case)], ms[("int8", case)]
    pairs = [y / x for x, y in zip(a, b)]
    print(f"| {case[6:]} | {statistics.median(a):.2f} | {statistics.median(b):.2f} | "
          f"{statistics.median(b) / statistics.median(a):.2f} | {min(pairs):.2f}-{max(pairs):.2f} |")
PY
