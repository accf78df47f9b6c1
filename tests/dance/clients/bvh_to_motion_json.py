#!/usr/bin/env python3
"""A BVH take (optionally gzipped) as write_motion_fixture's MOTION.json: joint names, parents,
rest offsets and per frame the root position and one local quaternion (x, y, z, w) per joint,
composed from each joint's own channel order. Used to put real motion capture through m2d's
writers and the real clients before a library holds it.

    bvh_to_motion_json.py TAKE.bvh[.gz] OUT.json [--scale S] [--first F] [--frames N] [--step K]

--scale multiplies offsets and positions (0.056444 turns the cgspeed CMU release's units into
metres); --step K keeps every K-th frame (fps / K).
"""
import argparse
import gzip
import json

import numpy
from scipy.spatial.transform import Rotation


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bvh")
    ap.add_argument("out")
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--frames", type=int, default=0)
    ap.add_argument("--step", type=int, default=1)
    a = ap.parse_args()
    opener = gzip.open if a.bvh.endswith(".gz") else open
    tok = opener(a.bvh, "rt").read().split()
    names, parents, offsets, channels, stack, in_end, i = [], [], [], [], [], False, 0
    while tok[i] != "MOTION":
        t = tok[i]
        if t in ("ROOT", "JOINT"):
            names.append(tok[i + 1])
            parents.append(stack[-1] if stack else -1)
            offsets.append([0.0, 0.0, 0.0])
            channels.append([])
            stack.append(len(names) - 1)
            i += 2
        elif t == "End":
            in_end = True
            i += 2
        elif t == "OFFSET":
            if not in_end:
                offsets[-1] = [float(x) * a.scale for x in tok[i + 1:i + 4]]
            i += 4
        elif t == "CHANNELS":
            n = int(tok[i + 1])
            channels[-1] = tok[i + 2:i + 2 + n]
            i += 2 + n
        else:
            if t == "}":
                if in_end:
                    in_end = False
                else:
                    stack.pop()
            i += 1
    total, frame_time = int(tok[i + 2]), float(tok[i + 5])
    values = numpy.array(tok[i + 6:], dtype=float).reshape(total, -1)
    last = total if a.frames <= 0 else min(total, a.first + a.frames * a.step)
    root, rotations = [], []
    for f in range(a.first, last, a.step):
        v, c = values[f], 0
        for j in range(len(names)):
            q = Rotation.identity()
            for ch in channels[j]:
                if ch.endswith("position"):
                    if j == 0:
                        root.append(v[c] * a.scale)
                else:  # channels listed left to right compose left to right: R = R1 R2 R3
                    q = q * Rotation.from_euler(ch[0].lower(), v[c], degrees=True)
                c += 1
            rotations.extend(q.as_quat().tolist())  # scipy: x, y, z, w
    json.dump({"names": names, "parents": parents, "offsets": offsets, "fps": 1 / frame_time / a.step,
               "root": root, "rotations": rotations}, open(a.out, "w"))


if __name__ == "__main__":
    main()
