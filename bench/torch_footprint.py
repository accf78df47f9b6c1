#!/usr/bin/python3
"""PyTorch's peak RSS for m2d-infer's network work on one song (issue 8 footprint comparison).

    torch_footprint.py export MODEL.m2dw OUT.pt [--half]   # E + P state_dict (fp32, or fp16)
    torch_footprint.py run OUT.pt PHRASES.npy [--threads 2] [--batch 8]

`run` is the PyTorch way of doing what m2d-infer does after the front end: torch.load the
checkpoint, build tools/m2d_torch.py's M2D without decoders, load_state_dict, then E + P over the
song's phrase tensors (m2d-analyze --phrase-tensors) in batches, under no_grad. An fp16
checkpoint is widened with model.float() (torch 1.13 has no fp16 convolution on the CPU).
It prints VmRSS/VmHWM after each stage; run it under /usr/bin/time -v for the peak.
"""
import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tools"))


def mem(stage: str) -> None:
    fields = {}
    with open("/proc/self/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            fields[k] = v.strip()
    print(f"{stage:24s} VmRSS {fields['VmRSS']:>12s}  VmHWM {fields['VmHWM']:>12s}", flush=True)


def main(argv) -> int:
    ap = argparse.ArgumentParser(prog="torch_footprint.py")
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("export")
    e.add_argument("model")
    e.add_argument("out")
    e.add_argument("--half", action="store_true")
    r = sub.add_parser("run")
    r.add_argument("checkpoint")
    r.add_argument("phrases")
    r.add_argument("--threads", type=int, default=2)
    r.add_argument("--batch", type=int, default=8)
    a = ap.parse_args(argv)
    import torch
    if a.cmd == "export":
        import m2dw
        m = m2dw.read(a.model)
        keep = ("encoder.", "predictor.")
        state = {n: torch.from_numpy(np.array(t, dtype=np.float32)) for n, t in m.tensors.items() if n.startswith(keep)}
        if a.half:
            state = {n: t.half() for n, t in state.items()}
        arch = dict(m.arch)
        arch.update(has_decoder_mel=False, has_decoder_melody=False, has_decoder_rhythm=False)
        torch.save({"arch": arch, "state": state}, a.out)
        return 0
    import m2d_torch
    torch.set_num_threads(a.threads)
    mem("start (torch imported)")
    ck = torch.load(a.checkpoint)
    mem("checkpoint loaded")
    model = m2d_torch.M2D(m2d_torch.M2DConfig.from_dict(ck["arch"]))
    model.load_state_dict(ck["state"], strict=False)
    del ck
    model = model.float().eval()
    mem("model built")
    x = np.load(a.phrases, mmap_mode="r")
    mem("phrases mapped")
    logits = []
    with torch.no_grad():
        for i in range(0, x.shape[0], a.batch):
            out = model(torch.from_numpy(np.ascontiguousarray(x[i:i + a.batch])))
            logits.append(out["logits"].numpy())
    mem("E + P done")
    print(f"{x.shape[0]} phrases, logits {np.concatenate(logits).shape}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
