#!/usr/bin/python3
"""Builds the demo dance-phrase library (models/demo_library/) from the raw dance data.

usage: tools/dance/build_library.py --raw DIR [--out DIR] [--fps 30] [--salsa-fps 60]
                                    [--phrase-beats 8] [--takes all|lead|solo]

--raw is the raw dance data folder: cmu/salsa/*.bvh.gz, cmu/solo/*.bvh.gz as listed in
models/demo_library/LICENSE.md (the CMU takes, gzip'd BVH).

Every CMU take (BVH: salsa, Indian, modern) is read with forward kinematics, reduced to the
13 COCO joints (docs/dance_library.md), turned to face the audience (+z, the facing averaged
over the first 2 s, fixed for the take, so turns remain visible to the detector), made in-place (pelvis x/z removed per
frame), scaled to body height 1 (p90 of head-to-ankle) and resampled to --fps. Its dance beats
come from the SPEC §7 detector on the frontal 2D projection (the same rule as
dance/beat_detect.cpp, re-stated in numpy below); runs of regular beats are cut into phrases of
--phrase-beats beats (4-16; a remainder of 4 or more beats is a phrase of its own), each clip
padded by half a beat on both sides for the crossfades and turned once more so that the
phrase's own mean facing is +z.

Deterministic: the same raw files give byte-identical output. The MoCap Toolbox takes are
GPL-2.0 and stay out of the library (docs/dance_library.md); Cyril.tsv (20 Hz, 8 s) is left out
as too short and too coarse.
"""
import argparse
import gzip
import json
import math
import pathlib
import re
import sys

import numpy as np

JOINTS = ["head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
          "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle"]
PARENTS = [-1, -1, -1, 1, 2, 3, 4, -1, -1, 7, 8, 9, 10]

# 13 joints per skeleton convention (the 2D projection of docs/dance_library.md).
MAPS = {
    "daz": ["head", "lShldr", "rShldr", "lForeArm", "rForeArm", "lHand", "rHand", "lThigh", "rThigh", "lShin", "rShin",
            "lFoot", "rFoot"],
    "motionbuilder": ["Head", "LeftArm", "RightArm", "LeftForeArm", "RightForeArm", "LeftHand", "RightHand", "LeftUpLeg",
                      "RightUpLeg", "LeftLeg", "RightLeg", "LeftFoot", "RightFoot"],
    "3dsmax": ["Head", "LeftShoulder", "RightShoulder", "LeftElbow", "RightElbow", "LeftWrist", "RightWrist", "LeftHip",
               "RightHip", "LeftKnee", "RightKnee", "LeftAnkle", "RightAnkle"],
}


def read_bvh(path):
    """Returns (joint names, global positions [F, J, 3], frame time) of a BVH file (gz or not)."""
    opener = gzip.open if str(path).endswith(".gz") else open
    with opener(path, "rt") as f:
        text = f.read()
    head, motion = text.split("MOTION", 1)
    tokens = head.split()
    names, parents, offsets, channels = [], [], [], []
    stack, i = [], 0
    while i < len(tokens):
        t = tokens[i]
        if t in ("ROOT", "JOINT"):
            names.append(tokens[i + 1])
            parents.append(stack[-1] if stack else -1)
            offsets.append(None)
            channels.append([])
            cur = len(names) - 1
            i += 2
        elif t == "End":
            names.append(None)  # end site: no channels
            parents.append(stack[-1])
            offsets.append(None)
            channels.append([])
            cur = len(names) - 1
            i += 2
        elif t == "{":
            stack.append(cur)
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            offsets[stack[-1]] = np.array([float(x) for x in tokens[i + 1:i + 4]])
            i += 4
        elif t == "CHANNELS":
            n = int(tokens[i + 1])
            channels[stack[-1]] = tokens[i + 2:i + 2 + n]
            i += 2 + n
        else:
            i += 1
    lines = motion.strip().splitlines()
    frames = int(re.search(r"Frames:\s*(\d+)", lines[0]).group(1))
    frame_time = float(re.search(r"Frame Time:\s*([0-9.eE+-]+)", lines[1]).group(1))
    data = np.array([[float(x) for x in ln.split()] for ln in lines[2:2 + frames]])
    fcount = data.shape[0]
    col = 0
    rot = [None] * len(names)
    pos = [None] * len(names)
    for j, chans in enumerate(channels):
        r = np.broadcast_to(np.eye(3), (fcount, 3, 3)).copy()
        trans = np.broadcast_to(offsets[j], (fcount, 3)).copy()
        for c in chans:
            v = data[:, col]
            col += 1
            if c.endswith("position"):
                trans[:, "XYZ".index(c[0])] = v + (offsets[j]["XYZ".index(c[0])] if parents[j] >= 0 else 0)
            else:
                a = np.radians(v)
                ca, sa = np.cos(a), np.sin(a)
                m = np.zeros((fcount, 3, 3))
                ax = "XYZ".index(c[0])
                o1, o2 = [k for k in range(3) if k != ax]
                m[:, ax, ax] = 1
                m[:, o1, o1] = ca
                m[:, o2, o2] = ca
                m[:, o1, o2] = -sa if ax != 1 else sa
                m[:, o2, o1] = sa if ax != 1 else -sa
                r = r @ m
        p = parents[j]
        if p < 0:
            rot[j], pos[j] = r, trans
        else:
            pos[j] = pos[p] + np.einsum("fij,fj->fi", rot[p], trans)
            rot[j] = rot[p] @ r
    keep = [j for j, n in enumerate(names) if n is not None]
    return [names[j] for j in keep], np.stack([pos[j] for j in keep], axis=1), frame_time


def resample(x, src_fps, dst_fps):
    """Box low-pass to the destination rate, then linear interpolation onto its frame times."""
    if src_fps > dst_fps:
        w = int(round(src_fps / dst_fps))
        if w > 1:
            k = np.ones(w) / w
            pad = np.concatenate([np.repeat(x[:1], w // 2, 0), x, np.repeat(x[-1:], w - 1 - w // 2, 0)])
            x = np.apply_along_axis(lambda s: np.convolve(s, k, mode="valid"), 0, pad)
    t_src = np.arange(x.shape[0]) / src_fps
    t_dst = np.arange(int(math.floor(t_src[-1] * dst_fps)) + 1) / dst_fps
    flat = x.reshape(x.shape[0], -1)
    out = np.stack([np.interp(t_dst, t_src, flat[:, c]) for c in range(flat.shape[1])], axis=1)
    return out.reshape((len(t_dst),) + x.shape[1:])


def normalise(p, fps):
    """Faces +z (facing of the first 2 s), in place (pelvis x/z removed), body height 1, pelvis y ~ 0."""
    lhip, rhip = p[:, 7], p[:, 8]
    n = max(1, min(len(p), int(2 * fps)))
    lat = (rhip - lhip)[:n].mean(0)
    facing = np.cross([0.0, 1.0, 0.0], lat)
    yaw = math.atan2(facing[0], facing[2])  # rotate by -yaw about y: facing -> +z
    c, s = math.cos(-yaw), math.sin(-yaw)
    ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    p = p @ ry.T
    pelvis = 0.5 * (p[:, 7] + p[:, 8])
    height = np.percentile(p[:, 0, 1] - np.minimum(p[:, 11, 1], p[:, 12, 1]), 90)
    out = p - pelvis[:, None, :] * np.array([1, 0, 1])
    out[:, :, 1] -= np.median(pelvis[:, 1])
    return (out / height).astype(np.float32), height


def face_front(clip):
    """Rotates a phrase about y so that its mean facing is +z: any phrase may follow any other,
    and a crossfade between opposite facings would fold the figure through itself."""
    lat = (clip[:, 8] - clip[:, 7]).mean(0)
    facing = np.cross([0.0, 1.0, 0.0], lat)
    yaw = math.atan2(facing[0], facing[2])
    c, s = math.cos(-yaw), math.sin(-yaw)
    return (clip @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]).T).astype(np.float32)


def detect_beats(s2d, fps, alpha_v=0.5, alpha_a=1 / math.sqrt(3), window=0.4, smooth=0.05):
    """SPEC §7, as dance/beat_detect.cpp: beat times (s) of a [F, J, 2] motion."""
    f = s2d.shape[0]
    if f < 5:
        return np.zeros(0)
    x = s2d.reshape(f, -1).astype(np.float64)
    if smooth > 0:
        sigma = smooth * fps
        r = int(math.ceil(3 * sigma))
        k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
        num = np.stack([np.convolve(x[:, c], k, mode="same") for c in range(x.shape[1])], axis=1)
        den = np.convolve(np.ones(f), k, mode="same")[:, None]
        x = num / den
    x = x.reshape(f, -1, 2)
    v = np.zeros(f)
    a = np.zeros(f)
    v[1:-1] = np.linalg.norm((x[2:] - x[:-2]) * 0.5 * fps, axis=2).sum(1)
    a[1:-1] = np.linalg.norm((x[2:] - 2 * x[1:-1] + x[:-2]) * fps * fps, axis=2).sum(1)
    inner = v[1:-1]
    t_v = inner.mean() - alpha_v * inner.std()
    t_a = alpha_a * t_v
    strength = np.full(f, -1.0)
    cand = np.zeros(f, bool)
    cand[1:-1] = (v[1:-1] < t_v) & (a[1:-1] > t_a)
    strength[cand] = (t_v - v[cand]) + (a[cand] - t_a)
    half = max(1, int(round(0.5 * window * fps)))
    beats = []
    for t in np.nonzero(cand)[0]:
        lo, hi = max(1, t - half), min(f - 2, t + half)
        w = strength[lo:hi + 1]
        if w.max() <= strength[t] and np.argmax(w) + lo == t:
            beats.append(t / fps)
    return np.array(beats)


def cut_phrases(beats, phrase_beats):
    """Runs of regular beats (each interval within [0.4, 2.2] x the median) cut into phrases of
    phrase_beats beats; a remainder of >= 4 beats is a phrase of its own. Returns lists of
    phrase_len + 1 boundary times."""
    if len(beats) < 5:
        return []
    iv = np.diff(beats)
    med = np.median(iv)
    runs, cur = [], [beats[0]]
    for i, d in enumerate(iv):
        if 0.4 * med <= d <= 2.2 * med:
            cur.append(beats[i + 1])
        else:
            runs.append(cur)
            cur = [beats[i + 1]]
    runs.append(cur)
    out = []
    for run in runs:
        i = 0
        while len(run) - 1 - i >= 4:
            n = min(phrase_beats, len(run) - 1 - i)
            if len(run) - 1 - i - n < 4 and len(run) - 1 - i - n > 0 and n + (len(run) - 1 - i - n) <= 16:
                n = len(run) - 1 - i  # absorb a short tail instead of dropping it
            out.append(list(run[i:i + n + 1]))
            i += n
    return out


def takes(raw, which, salsa_fps):
    cmu = raw / "cmu"
    out = []
    if which in ("all", "lead"):
        for p in sorted((cmu / "salsa").glob("*.bvh.gz")):
            trial = p.name.split("_scaled")[0]
            if which == "lead" and not trial.startswith("60_"):
                continue
            role = "lead" if trial.startswith("60_") else "follow"
            out.append(dict(path=p, id=f"salsa-{trial}", name=f"salsa {role} {trial}", style="salsa", skel="daz",
                            fps=salsa_fps, skip=0))
    out.append(dict(path=cmu / "solo" / "94_01.bvh.gz", id="indian-94_01", name="Indian dance 94_01", style="indian",
                    skel="3dsmax", fps=None, skip=0))
    out.append(dict(path=cmu / "solo" / "05_20-mb.bvh.gz", id="modern-05_20", name="modern dance 05_20", style="modern",
                    skel="motionbuilder", fps=None, skip=1))  # frame 0: the converter's T-pose
    out.append(dict(path=cmu / "solo" / "pirouette.bvh.gz", id="modern-pirouette", name="modern pirouette",
                    style="modern", skel="daz", fps=None, skip=0))
    return out


def options_without_raw(argv):
    """The command line minus --raw and its folder: the library records how it was cut, not
    where the input lay on the machine that built it."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a == "--raw":
            skip = True
        elif not a.startswith("--raw="):
            out.append(a)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    root = pathlib.Path(__file__).resolve().parents[2]
    ap.add_argument("--raw", required=True, help="the raw dance data folder (cmu/salsa, cmu/solo)")
    ap.add_argument("--out", default=str(root / "models" / "demo_library"))
    ap.add_argument("--fps", type=float, default=30)
    ap.add_argument("--salsa-fps", type=float, default=60,
                    help="the salsa takes' real frame rate (their header says 120; see docs/decisions/006-dance-beat-detector.md)")
    ap.add_argument("--phrase-beats", type=int, default=8)
    ap.add_argument("--takes", choices=["all", "lead", "solo"], default="all")
    ap.add_argument("--trim", type=float, default=0.5, help="seconds dropped at each end of a take")
    ap.add_argument("--beats-out", default="",
                    help="also write each take's dance beats to DIR/<take id>.json (seconds from the first frame "
                         "kept), the beat marks tools/dance/build_demo_library.sh gives m2d-library import")
    args = ap.parse_args()
    if not 4 <= args.phrase_beats <= 16:
        sys.exit("build_library: --phrase-beats must be in [4, 16]")
    raw, out = pathlib.Path(args.raw), pathlib.Path(args.out)
    (out / "clips").mkdir(parents=True, exist_ok=True)
    for old in (out / "clips").glob("*.npy"):
        old.unlink()
    phrases, report = [], []
    for take in takes(raw, args.takes, args.salsa_fps):
        names, pos, frame_time = read_bvh(take["path"])
        src_fps = take["fps"] or round(1.0 / frame_time)
        idx = [names.index(n) for n in MAPS[take["skel"]]]
        p = pos[take["skip"]:, idx, :]
        trim = int(args.trim * src_fps)
        p = p[trim:len(p) - trim]
        p = resample(p, src_fps, args.fps)
        p, height = normalise(p, args.fps)
        beats = detect_beats(p[:, :, :2], args.fps)
        cuts = cut_phrases(beats, args.phrase_beats)
        if args.beats_out:
            pathlib.Path(args.beats_out).mkdir(parents=True, exist_ok=True)
            (pathlib.Path(args.beats_out) / f"{take['id']}.json").write_text(
                json.dumps({"beats": [float(x) for x in beats], "fps": args.fps}) + "\n")
        med = float(np.median(np.diff(beats))) if len(beats) > 1 else 0.0
        report.append(f"{take['id']}: {len(p) / args.fps:.1f} s, {len(beats)} beats, median interval {med:.3f} s, "
                      f"{len(cuts)} phrases")
        for n, b in enumerate(cuts):
            b = np.array(b)
            pad = 0.5 * float(np.median(np.diff(b)))
            f0 = max(0, int(math.floor((b[0] - pad) * args.fps)))
            f1 = min(len(p) - 1, int(math.ceil((b[-1] + pad) * args.fps)))
            clip = np.ascontiguousarray(face_front(p[f0:f1 + 1]))
            pid = f"{take['id']}-{n:02d}"
            file = f"clips/{pid}.npy"
            np.save(out / file, clip)
            t0 = f0 / args.fps
            phrases.append({
                "id": pid, "name": f"{take['name']} #{n + 1}", "style": take["style"], "beats": len(b) - 1,
                "clip": file, "frame_rate": args.fps, "skeleton": "coco13",
                "beat_times": [round(float(x - t0), 4) for x in b],
                "tempo": round(60.0 / float(np.median(np.diff(b))), 2),
                "source": f"{take['path'].relative_to(raw)} at {src_fps:g} fps, "
                          f"{b[0] + args.trim:.3f}-{b[-1] + args.trim:.3f} s",
                "license": "CMU Graphics Lab Motion Capture Database terms (LICENSE.md)",
            })
    doc = {
        "format": "m2d-dance-library", "version": 1, "name": "m2d demo library (CMU motion capture)",
        "skeleton": {"name": "coco13", "joints": JOINTS, "parents": PARENTS, "up_axis": "y", "facing": "+z",
                     "units": "body height"},
        "built_by": "tools/dance/build_library.py " + " ".join(options_without_raw(sys.argv[1:])),
        "phrases": phrases,
    }
    (out / "library.json").write_text(json.dumps(doc, indent=1) + "\n")
    for line in report:
        print(line, file=sys.stderr)
    print(f"build_library: {len(phrases)} phrases in {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
