#!/usr/bin/env python3
"""Fits the m2d tracker's learned level choice (kLevelWeights in audio/beat_tracker.cpp,
docs/beats.md): per song of a training folder, m2d-analyze --tempo-candidates lists the tempi the
tracker weighed and their features (audio/beat_tracker.h, tempo_features); the true tempo is 60 /
the median interval of the .gt.json beats. A conditional logit (softmax over a song's candidates
of a linear score) is fitted to pick the candidate within 4 % of the true tempo; songs with none
are left out and counted. Prints the weights as C++ and the share of songs picked right.

Usage: /usr/bin/python3 tools/beat_net/train_tempo_choice.py TRAIN_DIR [--bin build/bin] [--jobs 2] [--l2 0.01]
       [--prior-bpm 130] [--prior-octaves 0.5] [--cache C.json]"""
import argparse
import glob
import json
import os
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch

PRIOR_BPM = 115.0  # kPriorBpm of audio/beat_tracker.cpp: the first feature is log2(bpm / 115)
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
    ap.add_argument("--prior-bpm", type=float, default=130.0,
                    help="centre of the fixed log-normal tempo prior (0: the prior's two weights are fitted too)")
    ap.add_argument("--prior-octaves", type=float, default=0.5, help="its width (standard deviation) in octaves")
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
    # The tempo prior: a fitted one follows the training set's tempi (even over 60-200 BPM, many
    # fast MMA songs), peaks near 200 BPM and doubles 100 BPM songs with busy eighths; a fixed
    # log-normal one (-0.5 ((log2(bpm / centre)) / width)^2, in the first two features) keeps to
    # the tempi dance music is played at, and the other weights are fitted around it.
    fixed = a.prior_bpm > 0
    prior_w = np.zeros(2)
    if fixed:
        c = np.log2(a.prior_bpm / PRIOR_BPM)
        prior_w = np.array([c / a.prior_octaves ** 2, -0.5 / a.prior_octaves ** 2])
    torch.manual_seed(0)
    w = torch.zeros(len(NAMES) - (2 if fixed else 0), dtype=torch.float64, requires_grad=True)
    optim = torch.optim.LBFGS([w], max_iter=500, line_search_fn="strong_wolfe")
    X = [torch.from_numpy(f[:, 2:] if fixed else f) for f, _, _ in songs]
    P = [torch.from_numpy(f[:, :2] @ prior_w) for f, _, _ in songs]
    y = [r for _, r, _ in songs]

    def closure():
        optim.zero_grad()
        loss = sum(-torch.log_softmax(x @ w + p, 0)[r] for x, p, r in zip(X, P, y)) / len(X) + l2 * (w ** 2).sum()
        loss.backward()
        return loss
    optim.step(closure)
    wt = np.concatenate([prior_w, w.detach().numpy()]) if fixed else w.detach().numpy()
    right = sum(int(np.argmax(f @ wt) == r) for f, r, _ in songs)
    print("fitted: right on %d of %d songs" % (right, len(songs)))
    print("constexpr double kLevelWeights[] = {%s};" % ", ".join("%.4f" % v for v in wt))
    for n, v in zip(NAMES, wt):
        print("  %-20s %+.4f" % (n, v))


if __name__ == "__main__":
    main()
