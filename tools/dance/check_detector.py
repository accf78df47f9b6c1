#!/usr/bin/python3
"""Cross-checks the numpy port of the SPEC §7 detector (build_library.py, which cut the demo
library) against the C++ one (dance/beat_detect.cpp, through m2d-eval) on real motion capture:
CMU 94_01 (Indian dance, 120 fps) as 13 joints at 30 fps, frontal projection.

usage: tools/dance/check_detector.py M2D_EVAL_BINARY TAKE.bvh.gz    exit 0 when they agree
TAKE is CMU 94_01 (tests/data/dance/94_01.bvh.gz, the copy the test suite uses).
They must find the same beats to within one frame (float32 vs float64 arithmetic may move a
near-tie), at least 95 % of them, and the median interval must be 0.5-0.6 s (the take's visible
kinetic period is 0.508 s, about 118 per minute).
"""
import json
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import build_library as bl  # noqa: E402


def main():
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    names, pos, ft = bl.read_bvh(pathlib.Path(sys.argv[2]))
    p = pos[:, [names.index(n) for n in bl.MAPS["3dsmax"]], :]
    p, _ = bl.normalise(bl.resample(p, round(1 / ft), 30), 30)
    ours = bl.detect_beats(p[:, :, :2], 30)
    with tempfile.TemporaryDirectory() as d:
        np.save(f"{d}/take.npy", p.astype(np.float32))
        pathlib.Path(f"{d}/beats.json").write_text(json.dumps([float(x) for x in ours]))
        r = subprocess.run([sys.argv[1], "--motion", f"{d}/take.npy", "--fps", "30", "--beats", f"{d}/beats.json"],
                           capture_output=True, text=True)
    if r.returncode:
        print(r.stderr, file=sys.stderr)
        return 1
    cpp = np.array(json.loads(r.stdout)["dance_beat_times"])
    matched = sum(np.min(np.abs(cpp - t)) <= 1 / 30 + 1e-9 for t in ours) if len(cpp) else 0
    med = float(np.median(np.diff(cpp)))
    print(f"numpy {len(ours)} beats, C++ {len(cpp)} beats, {matched} matched, C++ median interval {med:.3f} s")
    ok = len(ours) > 20 and matched >= 0.95 * len(ours) and abs(len(cpp) - len(ours)) <= 0.05 * len(ours) and 0.5 <= med <= 0.6
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
