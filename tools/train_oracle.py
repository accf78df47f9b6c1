#!/usr/bin/python3
"""PyTorch autograd reference of one predictor training step, for tests/train/test_oracle.cpp.

    /usr/bin/python3 tools/train_oracle.py OUT_DIR [--seed 1] [--batch 16] [--classes 16]
        [--embed 64 --hidden 128 --se 8 --blocks 3] [--no-shortcut]

Builds tools/m2d_torch.py's Predictor (the weight file's tensor names) in fp32 training mode,
with torch's own initialisation perturbed (BN gamma/beta and running statistics non-trivial),
and writes NPY files into OUT_DIR:
  before/<name>.npy   every parameter and BN buffer before the step (state_dict names)
  u.npy [n,E] f32, labels.npy [n] i64
  logits.npy, loss.npy (scalar as [1])
  grad/<name>.npy     every parameter's gradient (mean softmax cross-entropy)
  after/<name>.npy    parameters after one optimizer step (--optimizer adam: torch.optim.Adam
                      lr 1e-3; sgd: torch.optim.SGD lr 0.1 momentum 0.9; weight_decay 1e-2 both)
                      and the BN running statistics after the forward pass (momentum 0.1)
Adam's first step is lr·sign(g) wherever |g| >> eps, so it turns the rounding noise of a
near-zero gradient element into a full-size difference; the SGD variant checks the step where
that can't happen (the test uses Adam for one configuration and SGD for the other).
  config.json         the sizes and hyper-parameters used
"""
import argparse
import json
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from m2d_torch import M2DConfig, Predictor  # noqa: E402

LR = 1e-3
SGD_LR = 0.1
SGD_MOMENTUM = 0.9
WEIGHT_DECAY = 1e-2


def save(path, t):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    a = t.detach().cpu().numpy()
    np.save(path, a.astype(np.int64) if a.dtype.kind in "iu" else a.astype(np.float32))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--classes", type=int, default=16)
    ap.add_argument("--embed", type=int, default=64)
    ap.add_argument("--hidden", type=int, default=128)
    ap.add_argument("--se", type=int, default=8)
    ap.add_argument("--blocks", type=int, default=3)
    ap.add_argument("--no-shortcut", action="store_true")
    ap.add_argument("--optimizer", choices=["adam", "sgd"], default="adam")
    a = ap.parse_args()
    torch.manual_seed(a.seed)
    cfg = M2DConfig(embed_dim=a.embed, predictor_hidden=a.hidden, se_width=a.se, resatt_blocks=a.blocks,
                    num_classes=a.classes, resatt_shortcut=not a.no_shortcut)
    net = Predictor(cfg).float()
    with torch.no_grad():
        for name, t in net.state_dict().items():
            if "bn" in name and name.endswith("weight"):
                t.add_(0.2 * torch.randn_like(t))
            elif "bn" in name and name.endswith("bias"):
                t.add_(0.1 * torch.randn_like(t))
            elif name.endswith("running_mean"):
                t.add_(0.1 * torch.randn_like(t))
            elif name.endswith("running_var"):
                t.mul_(1 + 0.5 * torch.rand_like(t))
    net.train()
    for name, t in net.state_dict().items():
        if not name.endswith("num_batches_tracked"):
            save(os.path.join(a.out, "before", "predictor." + name + ".npy"), t)
    u = torch.randn(a.batch, a.embed)
    labels = torch.randint(0, a.classes, (a.batch,))
    save(os.path.join(a.out, "u.npy"), u)
    save(os.path.join(a.out, "labels.npy"), labels)
    lr = LR if a.optimizer == "adam" else SGD_LR
    opt = (torch.optim.Adam(net.parameters(), lr=lr, weight_decay=WEIGHT_DECAY) if a.optimizer == "adam" else
           torch.optim.SGD(net.parameters(), lr=lr, momentum=SGD_MOMENTUM, weight_decay=WEIGHT_DECAY))
    opt.zero_grad()
    logits = net(u)
    loss = torch.nn.functional.cross_entropy(logits, labels)
    loss.backward()
    save(os.path.join(a.out, "logits.npy"), logits)
    save(os.path.join(a.out, "loss.npy"), loss.reshape(1))
    for name, p in net.named_parameters():
        save(os.path.join(a.out, "grad", "predictor." + name + ".npy"), p.grad)
    opt.step()
    for name, t in net.state_dict().items():
        if not name.endswith("num_batches_tracked"):
            save(os.path.join(a.out, "after", "predictor." + name + ".npy"), t)
    with open(os.path.join(a.out, "config.json"), "w") as f:
        json.dump({"seed": a.seed, "batch": a.batch, "classes": a.classes, "embed": a.embed, "hidden": a.hidden,
                   "se": a.se, "blocks": a.blocks, "shortcut": not a.no_shortcut, "lr": lr,
                   "optimizer": a.optimizer, "momentum": SGD_MOMENTUM,
                   "weight_decay": WEIGHT_DECAY, "torch": torch.__version__}, f)


if __name__ == "__main__":
    main()
