#!/usr/bin/python3
"""PyTorch checkpoints to m2d weight files (.m2dw) and back, and random models for tests.

    convert.py IN.pt OUT.m2dw [--config paper|small] [--k K] [--dtype f32|f16|bf16] [--model-id ID]
    convert.py --to-torch IN.m2dw OUT.pt
    convert.py --random SEED [--config paper|small] [--k K] [--transition] [--dances] OUT.m2dw

IN.pt is either a plain state_dict of tools/m2d_torch.py's M2D (the configuration is inferred
from its shapes, or taken from --config/--k; resatt_shortcut cannot be seen in shapes and
defaults to true) or a dict {"config": {M2DConfig fields}, "state_dict": {...},
"metadata": {"m2d.frontend.sample_rate": 22050, ...}, "transition": [K,K]} (what --to-torch
writes). num_batches_tracked buffers are dropped; --to-torch puts zeros back, so
`M2D(M2DConfig.from_dict(ckpt["config"])).load_state_dict(ckpt["state_dict"])` works.

--random fills BN running_mean ~ N(0, 0.1), running_var ~ U(0.5, 1.5), weight ~ U(0.5, 1.5),
bias ~ N(0, 0.1); convolutions, transposed convolutions and linears get He-normal weights
(std sqrt(2 / fan_in), fan_in = the taps that reach one output; the last conv of each
bottleneck x0.3 and each projection x0.6, so that activations stay O(1) through the paper's 16
bottlenecks: see _gain) and N(0, 0.1) biases. The same
seed always gives the same bytes (NumPy's PCG64).
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import Dict, Optional

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import m2dw  # noqa: E402


def config_by_name(name: str, k: Optional[int]) -> dict:
    if name == "paper":
        a = dict(m2dw.PAPER_ARCH)
        if k is not None:
            a["num_classes"] = k
        return a
    if name == "small":
        return m2dw.small_arch(16 if k is None else k)
    raise SystemExit(f"convert.py: --config {name}: expected paper or small")


def infer_arch(sd: Dict[str, np.ndarray], where: str) -> dict:
    """The architecture a state_dict's names and shapes imply."""
    def shape(name):
        if name not in sd:
            raise m2dw.M2dwError(f"{where}: tensor '{name}' is missing; cannot infer the configuration "
                                 f"(is this a tools/m2d_torch.py M2D state_dict? else pass --config)")
        return sd[name].shape
    a = dict(m2dw.PAPER_ARCH)
    a["base_width"] = shape("encoder.conv1.weight")[0]
    a["blocks"] = [sum(1 for i in range(1000) if f"encoder.stages.{s}.{i}.conv1.weight" in sd) for s in range(4)]
    a["expansion"] = shape("encoder.stages.0.0.conv3.weight")[0] // a["base_width"]
    a["embed_dim"] = shape("encoder.conv6.weight")[0]
    a["resatt_blocks"] = sum(1 for r in range(1000) if f"predictor.blocks.{r}.fc1.weight" in sd)
    if a["resatt_blocks"]:
        a["predictor_hidden"] = shape("predictor.blocks.0.fc1.weight")[0]
        a["se_width"] = shape("predictor.blocks.0.se_down.weight")[0]
    a["num_classes"] = shape("predictor.output.weight")[0]
    for net in ("mel", "melody", "rhythm"):
        a[f"has_decoder_{net}"] = any(n.startswith(f"decoder_{net}.") for n in sd)
    return a


def _to_numpy(t) -> np.ndarray:
    if hasattr(t, "detach"):
        t = t.detach().cpu()
        if t.dtype.is_floating_point:
            t = t.float()
        return t.numpy()
    return np.asarray(t)


def _metadata_value(key: str, v):
    """A Python value as an m2dw (type, value) pair."""
    if isinstance(v, tuple) and len(v) == 2 and isinstance(v[0], int) and v[0] in m2dw.TYPE_NAMES:
        return v
    if isinstance(v, bool):
        return (m2dw.T_BOOL, v)
    if isinstance(v, (int, np.integer)):
        return (m2dw.T_I64, int(v))
    if isinstance(v, (float, np.floating)):
        return (m2dw.T_F64, float(v))
    if isinstance(v, str):
        return (m2dw.T_STRING, v)
    if isinstance(v, (list, tuple)):
        items = list(v)
        if all(isinstance(x, str) for x in items):
            return (m2dw.T_ARRAY, (m2dw.T_STRING, items))
        if all(isinstance(x, bool) for x in items) and items:
            return (m2dw.T_ARRAY, (m2dw.T_BOOL, items))
        if all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in items):
            return (m2dw.T_ARRAY, (m2dw.T_I64, [int(x) for x in items]))
        return (m2dw.T_ARRAY, (m2dw.T_F64, [float(x) for x in items]))
    raise m2dw.M2dwError(f"metadata key '{key}': cannot store a {type(v).__name__}")


def from_torch(src: str, config: Optional[str], k: Optional[int], model_id: Optional[str], dtype: int) -> m2dw.Model:
    import torch
    ckpt = torch.load(src, map_location="cpu")
    metadata, transition, arch = {}, None, None
    if isinstance(ckpt, dict) and "state_dict" in ckpt:
        sd = ckpt["state_dict"]
        if ckpt.get("config"):
            arch = dict(m2dw.PAPER_ARCH)
            unknown = sorted(set(ckpt["config"]) - set(arch))
            if unknown:
                raise m2dw.M2dwError(f"{src}: config has unknown fields {unknown} (expected M2DConfig's)")
            arch.update(ckpt["config"])
            arch["blocks"] = [int(b) for b in arch["blocks"]]
        metadata = dict(ckpt.get("metadata") or {})
        transition = ckpt.get("transition")
    elif isinstance(ckpt, dict):
        sd = ckpt
    else:
        raise m2dw.M2dwError(f"{src}: not a state_dict nor a {{'config', 'state_dict'}} dict but a {type(ckpt).__name__}")
    tensors = {n: _to_numpy(t).astype(np.float32) for n, t in sd.items() if not n.endswith(".num_batches_tracked")}
    if m2dw.TRANSITION in tensors:
        transition = tensors.pop(m2dw.TRANSITION)
    if config is not None:
        arch = config_by_name(config, k)
    elif arch is None:
        arch = infer_arch(tensors, src)
    if k is not None:
        arch["num_classes"] = k
    meta = {key: _metadata_value(key, v) for key, v in metadata.items() if key not in m2dw.ARCH_KEYS}
    if model_id is not None:
        meta["m2d.model.id"] = (m2dw.T_STRING, model_id)
    elif "m2d.model.id" not in meta:
        meta["m2d.model.id"] = (m2dw.T_STRING, os.path.splitext(os.path.basename(src))[0])
    if transition is not None:
        tensors[m2dw.TRANSITION] = _to_numpy(transition).astype(np.float32)
    dtypes = {n: (dtype if t.ndim >= 2 and n != m2dw.TRANSITION else m2dw.F32) for n, t in tensors.items()}
    return m2dw.Model(arch, meta, tensors, dtypes)


def to_torch(src: str, dst: str) -> None:
    import torch
    m = m2dw.read(src)
    sd = {}
    for name, t in m.tensors.items():
        if name == m2dw.TRANSITION:
            continue
        sd[name] = torch.from_numpy(np.array(t, dtype=np.float32))
        if name.endswith(".running_var"):
            sd[name[:-len("running_var")] + "num_batches_tracked"] = torch.tensor(0, dtype=torch.long)
    metadata = {}
    for key, t, v in m.metadata_entries():
        if key in m2dw.ARCH_KEYS:
            continue
        metadata[key] = list(v[1]) if t == m2dw.T_ARRAY else v
    ckpt = {"config": dict(m.arch), "state_dict": sd, "metadata": metadata}
    if m2dw.TRANSITION in m.tensors:
        ckpt["transition"] = torch.from_numpy(np.array(m.tensors[m2dw.TRANSITION]))
    tmp = dst + ".tmp.%d" % os.getpid()
    try:
        torch.save(ckpt, tmp)
        os.replace(tmp, dst)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _fan_in(name: str, shape) -> int:
    """Taps that reach one output element (He init keeps each layer's second moment)."""
    if name.startswith("decoder_mel.deconvs."):
        j = int(name.split(".")[2])
        # ConvTranspose2d [c_in, c_out, k, k]: layer 0 reads a 1x1 input (one tap per channel),
        # stride-2 k=4 layers reach (4/2)^2 taps, stride-1 k=3 layers 9
        taps = 1 if j == 0 else (shape[2] // (2 if shape[2] == 4 else 1)) ** 2
        return shape[0] * taps
    if name.startswith(("decoder_melody.deconvs.", "decoder_rhythm.deconvs.")):
        return shape[0]  # ConvTranspose1d k=2 stride 2: one tap per input channel
    return int(np.prod(shape[1:]))  # Conv / Linear [c_out, c_in, ...]


def _gain(name: str) -> float:
    """He init keeps a conv-BN-ReLU chain's scale, but a bottleneck adds its branch to the
    shortcut, and at full scale the sum grows ~1.7x per block (std ~3000 after the paper's 16).
    The branch's last conv x0.3 and the projection x0.6 keep every block's output std within
    0.84-1.14 on U(-1,1) input, paper configuration (docs/decisions/009-random-weights.md)."""
    if name.startswith("encoder.stages.") and name.endswith(".conv3.weight"):
        return 0.3
    if name.startswith("encoder.stages.") and name.endswith(".downsample.0.weight"):
        return 0.6
    return 1.0


def random_model(seed: int, arch: dict, transition: bool, dances: bool, dtype: int) -> m2dw.Model:
    rng = np.random.default_rng(seed)
    tensors = {}
    specs = m2dw.expected_tensors(arch)
    bn_layers = {n[:-len(".running_var")] for n, _ in specs if n.endswith(".running_var")}
    for name, shape in specs:
        layer, leaf = name.rsplit(".", 1)
        is_bn = layer in bn_layers
        if leaf == "running_mean":
            v = rng.normal(0.0, 0.1, shape)
        elif leaf == "running_var":
            v = rng.uniform(0.5, 1.5, shape)
        elif is_bn and leaf == "weight":
            v = rng.uniform(0.5, 1.5, shape)
        elif leaf == "bias":
            v = rng.normal(0.0, 0.1, shape)
        else:
            v = rng.normal(0.0, _gain(name) * np.sqrt(2.0 / _fan_in(name, shape)), shape)
        tensors[name] = v.astype(np.float32)
    k = arch["num_classes"]
    meta = {"m2d.model.id": (m2dw.T_STRING, f"random-seed{seed}")}
    if transition:
        m = rng.uniform(0.01, 1.0, (k, k))
        tensors[m2dw.TRANSITION] = (m / m.sum(axis=1, keepdims=True)).astype(np.float32)
    if dances:
        meta["m2d.model.dance_ids"] = (m2dw.T_ARRAY, (m2dw.T_STRING, [f"dance_{i:04d}" for i in range(k)]))
        meta["m2d.model.dance_names"] = (m2dw.T_ARRAY, (m2dw.T_STRING, [f"Random dance {i}" for i in range(k)]))
        meta["m2d.model.dance_beats"] = (m2dw.T_ARRAY, (m2dw.T_I64, [int(b) for b in rng.choice([4, 8, 16], k)]))
    dtypes = {n: (dtype if t.ndim >= 2 and n != m2dw.TRANSITION else m2dw.F32) for n, t in tensors.items()}
    return m2dw.Model(arch, meta, tensors, dtypes)


def main(argv) -> int:
    ap = argparse.ArgumentParser(prog="convert.py", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--to-torch", action="store_true", help="IN.m2dw OUT.pt")
    mode.add_argument("--random", type=int, metavar="SEED", help="OUT.m2dw: a random model")
    ap.add_argument("paths", nargs="+", metavar="PATH")
    ap.add_argument("--config", choices=["paper", "small"], help="architecture (default: inferred, or paper for --random)")
    ap.add_argument("--k", type=int, help="number of dance phrases K (default 1101 paper, 16 small)")
    ap.add_argument("--dtype", choices=["f32", "f16", "bf16"], default="f32",
                    help="storage of the weights (rank >= 2); biases, BN and the transition stay f32")
    ap.add_argument("--model-id", help="m2d.model.id (default: the input's file name)")
    ap.add_argument("--transition", action="store_true", help="--random: add a random row-stochastic M")
    ap.add_argument("--dances", action="store_true", help="--random: add dance ids, names and lengths in beats")
    args = ap.parse_args(argv)
    dtype = {"f32": m2dw.F32, "f16": m2dw.F16, "bf16": m2dw.BF16}[args.dtype]
    want = 1 if args.random is not None else 2
    if len(args.paths) != want:
        ap.error(f"expected {want} path(s), got {len(args.paths)}")
    try:
        if args.to_torch:
            to_torch(args.paths[0], args.paths[1])
            print(f"{args.paths[1]}: written from {args.paths[0]}")
            return 0
        if args.random is not None:
            arch = config_by_name(args.config or "paper", args.k)
            model = random_model(args.random, arch, args.transition, args.dances, dtype)
            if args.model_id:
                model.metadata["m2d.model.id"] = (m2dw.T_STRING, args.model_id)
            out = args.paths[0]
        else:
            model = from_torch(args.paths[0], args.config, args.k, args.model_id, dtype)
            out = args.paths[1]
        m2dw.write(out, model)
        counts = ", ".join(f"{net} {m2dw.parameter_count(model.arch, net):,d}" for net in m2dw.NETWORKS
                           if m2dw.parameter_count(model.arch, net))
        print(f"{out}: {len(model.tensors)} tensors ({counts} parameters), {os.path.getsize(out):,d} bytes")
    except m2dw.M2dwError as e:
        print(f"convert.py: {e}", file=sys.stderr)
        return 3
    except OSError as e:
        print(f"convert.py: {e}", file=sys.stderr)
        return 4
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
