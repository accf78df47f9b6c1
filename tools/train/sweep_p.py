#!/usr/bin/python3
"""Chooses the predictor's training settings without looking at the held-out songs: leave one
labelled song out (all its phrasings), train P on the other labelled songs with m2d-coascent
--rounds 0, and score the left-out song's phrases against the rule's labels.

    sweep_p.py --model SCALED.m2dw --sets DIR --coascent BIN/m2d-coascent
               [--epochs 30,100,300] [--weight-decay 1e-3,1e-2,1e-1] [--lr 3e-3] [--json OUT]

Prints one line per setting: mean top-1 / top-5 over the folds (each fold weighted by its
phrases). P's forward runs in PyTorch (tools/m2d_torch.py) on the file m2d-coascent wrote, in
eval mode, on the u of the JSONL rows (already at unit spread, scale_embedding.py).
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))
import m2dw  # noqa: E402
from m2d_torch import M2D, M2DConfig  # noqa: E402


def predictor_logits(path: str, u: np.ndarray) -> np.ndarray:
    m = m2dw.read(path)
    k = m.tensors["predictor.output.weight"].shape[0]
    net = M2D(M2DConfig.small(k=k)).predictor
    sd = {n[len("predictor."):]: torch.from_numpy(np.array(t)) for n, t in m.tensors.items() if n.startswith("predictor.")}
    net.load_state_dict(sd, strict=False)
    net.eval()
    with torch.no_grad():
        return net(torch.from_numpy(u.astype(np.float32))).numpy()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True)
    ap.add_argument("--sets", required=True)
    ap.add_argument("--coascent", required=True)
    ap.add_argument("--epochs", default="30,100,300")
    ap.add_argument("--weight-decay", default="1e-3,1e-2,1e-1")
    ap.add_argument("--lr", default="3e-3")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json")
    a = ap.parse_args()
    torch.set_num_threads(1)
    rows = [json.loads(line) for line in open(os.path.join(a.sets, "labelled.jsonl"))]
    m = m2dw.read(a.model)
    ids = list(m.metadata["m2d.model.dance_ids"][1][1])
    base = [r["song"].split("#")[0] for r in rows]
    songs = sorted(set(base))
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for ep, wd, lr in itertools.product(a.epochs.split(","), a.weight_decay.split(","), a.lr.split(",")):
            hit1 = hit5 = total = 0
            for s in songs:
                train = os.path.join(tmp, "train.jsonl")
                with open(train, "w") as f:
                    for r, b in zip(rows, base):
                        if b != s:
                            f.write(json.dumps(r) + "\n")
                out = os.path.join(tmp, "p.m2dw")
                subprocess.run([a.coascent, "--model", a.model, "--labelled", train, "--unlabelled", train, "--init", "random",
                                "--epochs", ep, "--batch", "32", "--lr", lr, "--weight-decay", wd, "--seed", str(a.seed),
                                "--threads", "1", "--rounds", "0", "--out", out], check=True, stdout=subprocess.DEVNULL)
                val = [r for r, b in zip(rows, base) if b == s]
                logits = predictor_logits(out, np.array([r["u"] for r in val]))
                truth = np.array([ids.index(r["dance_id"]) for r in val])
                order = np.argsort(-logits, axis=1)
                hit1 += int((order[:, 0] == truth).sum())
                hit5 += int((order[:, :5] == truth[:, None]).any(1).sum())
                total += len(val)
            res = {"epochs": int(ep), "weight_decay": float(wd), "lr": float(lr), "top1": hit1 / total, "top5": hit5 / total}
            results.append(res)
            print(json.dumps(res), flush=True)
    best = max(results, key=lambda r: (r["top1"], r["top5"]))
    print("best:", json.dumps(best))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"results": results, "best": best}, f, indent=1)


if __name__ == "__main__":
    main()
