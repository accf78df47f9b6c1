#!/usr/bin/python3
"""Gives the pre-trained encoder's embedding u unit spread per channel, without changing what
the rest of the graph computes.

    scale_embedding.py --ckpt IN.pt --sets DIR --out OUT.pt

After a short pre-training u varies by ~1 % of its mean across phrases (per-channel std ~0.005
against |mean| ~0.3), and the predictor trained on it in C++ collapses onto a few classes. u and
ft are linear in conv6, so dividing conv6's weight and bias of channel c by s_c (the std of u_c
over the training phrases of DIR/labelled.jsonl + unlabelled.jsonl) divides u_c and ft_c by s_c
exactly; multiplying the input channel c of the first layer of D1, D2 and D3 by s_c undoes it for
the decoders (D1's first layer has no bias, D2/D3's bias does not see the input), so only P sees
the rescaled u. The JSONL files' u are divided by s in place: the same values m2d-infer gives
with the new weights, up to float rounding.
"""
from __future__ import annotations

import argparse
import json
import os

import numpy as np
import torch


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", required=True)
    ap.add_argument("--sets", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    files = {n: os.path.join(a.sets, n + ".jsonl") for n in ("labelled", "unlabelled", "heldout")}
    rows = {n: [json.loads(line) for line in open(p)] for n, p in files.items()}
    u = np.array([r["u"] for n in ("labelled", "unlabelled") for r in rows[n]], np.float64)
    s = u.std(axis=0)
    s = np.where(s > 1e-12, s, 1.0)
    ckpt = torch.load(a.ckpt, map_location="cpu")
    sd = ckpt["state_dict"]
    st = torch.from_numpy(s).float()
    sd["encoder.conv6.weight"] = sd["encoder.conv6.weight"] / st[:, None, None, None]
    sd["encoder.conv6.bias"] = sd["encoder.conv6.bias"] / st
    for name in ("decoder_mel.deconvs.0.weight", "decoder_melody.deconvs.0.weight", "decoder_rhythm.deconvs.0.weight"):
        if name in sd:
            w = sd[name]
            sd[name] = w * st.view(-1, *([1] * (w.dim() - 1)))
    ckpt.setdefault("metadata", {})["m2d.train.embedding_scale"] = \
        "conv6 channels divided by the std of u over the training phrases (tools/train/scale_embedding.py)"
    torch.save(ckpt, a.out + ".tmp")
    os.replace(a.out + ".tmp", a.out)
    for n, p in files.items():
        with open(p + ".tmp", "w") as f:
            for r in rows[n]:
                r["u"] = [float(f"{z:.7g}") for z in np.asarray(r["u"]) / s]
                f.write(json.dumps(r) + "\n")
        os.replace(p + ".tmp", p)
    print(f"scale_embedding.py: u std per channel {s.min():.3g}..{s.max():.3g}; wrote {a.out}")


if __name__ == "__main__":
    main()
