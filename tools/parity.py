#!/usr/bin/python3
"""The C++ reference graph against the PyTorch oracle on a random model.

    parity.py --config paper|small --seed S --batch B [--bin build/bin/m2d-infer] [--threads T]
              [--decoders mel,melody,rhythm|none] [--resatt-shortcut 0|1] [--dtype f32|f16|bf16]

Builds a random model (tools/convert.py's random_model: He-scaled weights, non-trivial BN
statistics, so BN folding is exercised), writes it as .m2dw, runs tools/m2d_torch.py's M2D on
it (eval mode, fp32) and `m2d-infer --input-tensor` on the same seeded N(0,1) input, and prints
a JSON object {output: max|a-b| / max|b|} with b the PyTorch value, for every output. Exits 1
when an error is above --tolerance (1e-4) or the top-1 dance phrase differs for a phrase,
2 on a usage or run failure. With --dtype f16/bf16 the weights (rank >= 2) are stored rounded
and PyTorch runs on the same rounded values, so the bar stays 1e-4.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import convert  # noqa: E402
import m2dw  # noqa: E402

OUTPUTS = ("logits", "u", "ft", "mel", "melody", "rhythm")


def max_rel_error(a: np.ndarray, b: np.ndarray) -> float:
    scale = float(np.max(np.abs(b)))
    diff = float(np.max(np.abs(a.astype(np.float64) - b.astype(np.float64))))
    return diff / scale if scale > 0 else diff


def torch_outputs(arch: dict, tensors: dict, x: np.ndarray, threads: int) -> dict:
    import torch
    import m2d_torch
    torch.set_num_threads(max(1, threads))
    model = m2d_torch.M2D(m2d_torch.M2DConfig.from_dict(dict(arch)))
    state = {n: torch.from_numpy(np.array(t, dtype=np.float32)) for n, t in tensors.items() if n != m2dw.TRANSITION}
    missing, unexpected = model.load_state_dict(state, strict=False)
    missing = [n for n in missing if not n.endswith("num_batches_tracked")]
    if missing or unexpected:
        raise SystemExit(f"parity.py: the random model and M2D disagree: missing {missing}, unexpected {unexpected}")
    model.eval()
    with torch.no_grad():
        out = model(torch.from_numpy(x))
    return {k: v.numpy() for k, v in out.items()}


def main(argv) -> int:
    ap = argparse.ArgumentParser(prog="parity.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", choices=["paper", "small"], default="small")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--batch", type=int, default=1)
    ap.add_argument("--bin", default="build/bin/m2d-infer", help="the m2d-infer executable")
    ap.add_argument("--threads", type=int, default=1, help="threads for m2d-infer and torch")
    ap.add_argument("--tolerance", type=float, default=1e-4)
    ap.add_argument("--decoders", default="mel,melody,rhythm", help="decoders present: a comma list, or none")
    ap.add_argument("--dtype", choices=["f32", "f16", "bf16"], default="f32", help="weight storage in the file")
    ap.add_argument("--resatt-shortcut", type=int, choices=[0, 1], default=1, help="Res-Att y = x + h*s (1) or h*s (0)")
    args = ap.parse_args(argv)
    if args.batch < 1:
        ap.error(f"--batch {args.batch}: expected >= 1")
    if not (os.path.isfile(args.bin) and os.access(args.bin, os.X_OK)):
        print(f"parity.py: {args.bin}: no such executable (build m2d-infer, or pass --bin)", file=sys.stderr)
        return 2

    arch = convert.config_by_name(args.config, None)
    decoders = set() if args.decoders == "none" else set(args.decoders.split(","))
    if decoders - {"mel", "melody", "rhythm"}:
        ap.error(f"--decoders {args.decoders}: expected a comma list of mel, melody, rhythm, or none")
    for d in ("mel", "melody", "rhythm"):
        arch[f"has_decoder_{d}"] = d in decoders
    arch["resatt_shortcut"] = bool(args.resatt_shortcut)
    dtype = {"f32": m2dw.F32, "f16": m2dw.F16, "bf16": m2dw.BF16}[args.dtype]
    model = convert.random_model(args.seed, arch, transition=False, dances=False, dtype=dtype)
    for name, t in model.tensors.items():  # what the file will hold, for PyTorch too
        code = model.dtypes.get(name, m2dw.F32)
        model.tensors[name] = m2dw.decode(m2dw.encode(t, code), code, t.shape)
    rng = np.random.default_rng(args.seed + 1_000_003)
    x = rng.standard_normal((args.batch, 1, arch["input_frames"], arch["input_bands"])).astype(np.float32)

    with tempfile.TemporaryDirectory(prefix="m2d-parity-") as tmp:
        weights = os.path.join(tmp, "model.m2dw")
        m2dw.write(weights, model)
        np.save(os.path.join(tmp, "x.npy"), x)
        out_dir = os.path.join(tmp, "out")
        try:
            run = subprocess.run([args.bin, "--model", weights, "--input-tensor", os.path.join(tmp, "x.npy"),
                                  "--output-dir", out_dir, "--threads", str(args.threads)],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        except OSError as e:
            print(f"parity.py: cannot run {args.bin}: {e}", file=sys.stderr)
            return 2
        if run.returncode != 0:
            print(f"parity.py: {args.bin} failed ({run.returncode}): {run.stderr.strip()}", file=sys.stderr)
            return 2
        ours = {k: np.load(os.path.join(out_dir, k + ".npy")) for k in OUTPUTS
                if os.path.exists(os.path.join(out_dir, k + ".npy"))}

    theirs = torch_outputs(model.arch, model.tensors, x, args.threads)
    errors, ok = {}, True
    for k in OUTPUTS:
        if k not in theirs:
            continue
        if k not in ours:
            print(f"parity.py: m2d-infer wrote no {k}.npy", file=sys.stderr)
            ok = False
            continue
        if ours[k].shape != theirs[k].shape:
            print(f"parity.py: {k}: shape {list(ours[k].shape)}, PyTorch gives {list(theirs[k].shape)}", file=sys.stderr)
            ok = False
            continue
        errors[k] = max_rel_error(ours[k], theirs[k])
        ok &= errors[k] <= args.tolerance
    print(json.dumps(errors, sort_keys=False))
    if "logits" in ours and ours["logits"].shape == theirs["logits"].shape:
        agree = int(np.sum(np.argmax(ours["logits"], 1) == np.argmax(theirs["logits"], 1)))
        print(f"parity.py: {args.config} seed {args.seed} batch {args.batch}: top-1 agrees on {agree}/{args.batch}",
              file=sys.stderr)
        ok &= agree == args.batch
    if not ok:
        print(f"parity.py: FAILED (tolerance {args.tolerance:g})", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
