#!/usr/bin/env python3
"""Fits the m2d tracker's learned level choice (kLevelWeights in audio/beat_tracker.cpp,
docs/beats.md): per song of a training folder, m2d-analyze --tempo-candidates lists the tempi the
tracker weighed and their features (audio/beat_tracker.h, tempo_features); the true tempo is 60 /
the median interval of the .gt.json beats. A conditional logit (softmax over a song's candidates
of a linear score) is fitted to pick the candidate within 4 % of the true tempo; songs with none
are left out and counted. Prints the weights as C++ and the share of songs picked right.

Usage: /usr/bin/python3 tools/beat_net/train_tempo_choice.py TRAIN_DIR [--bin build/bin] [--jobs 2] [--l2 0.01]"""
import argparse
import glob
import json
import os
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch

NAMES = ["log2(bpm/115)", "its square", "log salience share", "log comb", "ratio2", "ratio3", "even x2"]


def candidates(binary, audio, tmp):
    out = os.path.join(tmp, os.path.basename(audio) + ".cands.json")
    subprocess.run([binary, audio, "--json", out + ".a.json", "--tempo-candidates", out, "--threads", "1"], check=True,
                   stdout=subprocess.DEVNULL)
    with open(out) as f:
        return json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("train_dir")
    ap.add_argument("--bin", default="build/bin")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--l2", type=float, default=0.01)
    ap.add_argument("--cache", default="", help="the candidates of an earlier run on the same folder and build (JSON)")
    a = ap.parse_args()
    binary, jobs, l2 = os.path.join(a.bin, "m2d-analyze"), a.jobs, a.l2
    gts = sorted(glob.glob(os.path.join(a.train_dir, "*.gt.json")))
    if a.cache and os.path.exists(a.cache):
        with open(a.cache) as f:
            all_cands = json.load(f)
    else:
        with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(jobs) as ex:
            all_cands = list(ex.map(lambda g: candidates(binary, g[:-len(".gt.json")] + ".flac", tmp), gts))
        if a.cache:
            with open(a.cache, "w") as f:
                json.dump(all_cands, f)
    songs, missing, ratios = [], 0, []
    for g, cands in zip(gts, all_cands):
        with open(g) as f:
            beats = json.load(f)["beats"]
        truth = 60.0 / np.median(np.diff(beats))
        right = [i for i, c in enumerate(cands) if abs(c["bpm"] / truth - 1) < 0.04]
        if not right:
            missing += 1
            continue
        chosen = [c["chosen"] for c in cands].index(True)
        songs.append((np.array([c["features"] for c in cands]), right[0], chosen))
        ratios.append(cands[chosen]["bpm"] / truth)
        if abs(ratios[-1] - 1) >= 0.04 and os.environ.get("M2D_LIST_WRONG"):
            print("  wrong: %s true %.1f chosen %.1f" % (os.path.basename(g), truth, cands[chosen]["bpm"]))
    print("%d songs, %d without a candidate at the true tempo; the current choice is right on %d" % (
        len(gts), missing, sum(r == ch for _, r, ch in songs)))
    wrong = [r for r in ratios if abs(r - 1) >= 0.04]
    print("wrong choices, chosen / true tempo:", " ".join("x%.2f" % r for r in sorted(wrong)))
    torch.manual_seed(0)
    w = torch.zeros(len(NAMES), dtype=torch.float64, requires_grad=True)
    optim = torch.optim.LBFGS([w], max_iter=500, line_search_fn="strong_wolfe")
    X = [torch.from_numpy(f) for f, _, _ in songs]
    y = [r for _, r, _ in songs]

    def closure():
        optim.zero_grad()
        loss = sum(-torch.log_softmax(x @ w, 0)[r] for x, r in zip(X, y)) / len(X) + l2 * (w ** 2).sum()
        loss.backward()
        return loss
    optim.step(closure)
    wt = w.detach().numpy()
    right = sum(int(np.argmax(f @ wt) == r) for f, r, _ in songs)
    print("fitted: right on %d of %d songs" % (right, len(songs)))
    print("constexpr double kLevelWeights[] = {%s};" % ", ".join("%.4f" % v for v in wt))
    for n, v in zip(NAMES, wt):
        print("  %-20s %+.4f" % (n, v))


if __name__ == "__main__":
    main()
