#!/usr/bin/python3
"""m2d against PyTorch and ONNX Runtime on the same graph, shapes, weights and threads.

    bench/compare.py [--rounds 5] [--repeat 5] [--threads 2] [--build build] [--out results.json]

Cases (ms per phrase): EP/bs1, EP/bs8, EP/bs32 (encoder + predictor, x -> logits) and D1/bs8
(the mel decoder, u -> mel). Systems: m2d (m2d-bench, fast backend), PyTorch 1.13 with 2
threads as frozen + optimize_for_inference TorchScript and as eager, and ONNX Runtime (CPU, via
Node, bench/ort/ort_bench.js; install with bench/setup.sh). All run one after another inside
every round, so that a noisy host slows them alike; each figure is the best and the median of
all timed runs of all rounds. One random paper-configuration model (tools/m2d_torch.py
randomize_, converted with tools/convert.py) feeds every system. Run with Debian's OpenBLAS
installed (libopenblas0-pthread) for the stronger PyTorch.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tools"))

import torch  # noqa: E402
from m2d_torch import M2D  # noqa: E402

CASES = [("EP", 1), ("EP", 8), ("EP", 32), ("D1", 8)]


class EP(torch.nn.Module):
    def __init__(self, m):
        super().__init__()
        self.encoder, self.predictor = m.encoder, m.predictor

    def forward(self, x):
        return self.predictor(self.encoder(x)[1])


class D1(torch.nn.Module):
    def __init__(self, m):
        super().__init__()
        self.decoder_mel = m.decoder_mel

    def forward(self, u):
        return self.decoder_mel(u)


def inputs(net, batch):
    g = torch.Generator().manual_seed(batch)
    if net == "EP":
        return torch.rand((batch, 1, 128, 128), generator=g) * 2 - 1
    return torch.rand((batch, 512), generator=g) * 0.2


def time_torch(fn, x, repeat, warmup):
    with torch.no_grad():
        for _ in range(warmup):
            fn(x)
        out = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn(x)
            out.append((time.perf_counter() - t0) * 1e3)
    return out


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per case, system and round")
    ap.add_argument("--warmup", type=int, default=1,
                    help="untimed runs before them, the same for every system (steady state: 5 or more)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"), help="build folder with bin/m2d-bench")
    ap.add_argument("--out", help="write every sample and the summary as JSON")
    ap.add_argument("--no-eager", action="store_true", help="skip PyTorch eager (the slowest peer)")
    args = ap.parse_args(argv)

    bench = os.path.join(args.build, "bin", "m2d-bench")
    if not os.path.exists(bench):
        sys.exit(f"compare.py: {bench} not found (build m2d-bench, or pass --build)")
    node_dir = os.path.join(HERE, "ort")
    if not os.path.isdir(os.path.join(node_dir, "node_modules", "onnxruntime-node")):
        sys.exit("compare.py: ONNX Runtime for Node is missing; run bench/setup.sh")

    torch.set_num_threads(args.threads)
    # The model in three formats and an ONNX file per case: ~700 MB, removed however the run ends.
    with tempfile.TemporaryDirectory(prefix="m2d-compare-") as tmp:
        return measure(args, bench, node_dir, tmp)


def measure(args, bench, node_dir, tmp):
    model = M2D().randomize_(1).eval()
    pt = os.path.join(tmp, "model.pt")
    m2dw = os.path.join(tmp, "model.m2dw")
    torch.save(model.state_dict(), pt)
    subprocess.run([sys.executable, os.path.join(ROOT, "tools", "convert.py"), pt, m2dw], check=True,
                   stdout=subprocess.DEVNULL)

    nets = {"EP": EP(model).eval(), "D1": D1(model).eval()}
    frozen, onnx_cases = {}, []
    for net, batch in CASES:
        x = inputs(net, batch)
        with torch.no_grad():
            traced = torch.jit.trace(nets[net], x)
            frozen[(net, batch)] = torch.jit.optimize_for_inference(torch.jit.freeze(traced.eval()))
        path = os.path.join(tmp, f"{net}_bs{batch}.onnx")
        torch.onnx.export(nets[net], x, path, opset_version=13, input_names=["x"], output_names=["y"])
        dims = ",".join(str(d) for d in x.shape[1:])
        onnx_cases.append(f"{net}/bs{batch}={path}:x:{batch}:{dims}")

    samples = {}  # (system, case) -> [ms per phrase]

    def add(system, case, batch_ms, batch):
        samples.setdefault((system, case), []).extend(t / batch for t in batch_ms)

    for r in range(args.rounds):
        # m2d: every timed run of m2d-bench's graph entries, already per phrase.
        out = subprocess.run([bench, "--json", "--model", m2dw, "--threads", str(args.threads), "--repeat",
                              str(args.repeat), "--warmup", str(args.warmup), "--filter", "graph/(EP|D1)/",
                              "--batch", "1"],
                             check=True, capture_output=True, text=True).stdout
        for row in json.loads(out):
            if row["name"].startswith("graph/"):
                case = row["name"][len("graph/"):]
                if any(case == f"{n}/bs{b}" for n, b in CASES):
                    samples.setdefault(("m2d", case), []).extend(row["samples_ms"])
        for net, batch in CASES:
            x = inputs(net, batch)
            add("torch-frozen", f"{net}/bs{batch}", time_torch(frozen[(net, batch)], x, args.repeat, args.warmup), batch)
            if not args.no_eager:
                add("torch-eager", f"{net}/bs{batch}", time_torch(nets[net], x, args.repeat, args.warmup), batch)
        out = subprocess.run(["node", os.path.join(node_dir, "ort_bench.js"), "--threads", str(args.threads),
                              "--repeat", str(args.repeat), "--warmup", str(args.warmup)] + onnx_cases, check=True, capture_output=True,
                             text=True, cwd=node_dir).stdout
        for name, ms in json.loads(out).items():
            add("onnxruntime", name, ms, int(name.split("bs")[1]))
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr)

    systems = ["m2d", "onnxruntime", "torch-frozen"] + ([] if args.no_eager else ["torch-eager"])
    summary = {}
    print(f"ms per phrase, {args.threads} threads, {args.rounds} rounds x {args.repeat} runs after {args.warmup} "
          "warm-up (best / median)")
    print("| case | " + " | ".join(systems) + " | m2d/ORT (median) | m2d/torch-frozen (median) |")
    print("|---" * (len(systems) + 3) + "|")
    for net, batch in CASES:
        case = f"{net}/bs{batch}"
        cells = []
        for s in systems:
            v = samples.get((s, case), [])
            best, med = (min(v), statistics.median(v)) if v else (float("nan"), float("nan"))
            summary[f"{s}/{case}"] = {"best": best, "median": med}
            cells.append(f"{best:.2f} / {med:.2f}")
        m = summary[f"m2d/{case}"]["median"]
        ratio_ort = m / summary[f"onnxruntime/{case}"]["median"]
        ratio_pt = m / summary[f"torch-frozen/{case}"]["median"]
        print(f"| {case} | " + " | ".join(cells) + f" | {ratio_ort:.2f} | {ratio_pt:.2f} |")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"summary": summary, "samples": {f"{s}/{c}": v for (s, c), v in samples.items()}}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
