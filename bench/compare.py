#!/usr/bin/python3
"""m2d against PyTorch and ONNX Runtime on the same graph, shapes, weights and threads.

    bench/compare.py [--rounds 15] [--repeat 2] [--threads 2] [--build build] [--out results.json]
                     [--precision bf16 | --precision int8 --calibration PHRASES.npy [--onednn-build DIR]]
                     [--no-ort] [--no-eager]

Cases (ms per phrase): EP/bs1, EP/bs8, EP/bs32 (encoder + predictor, x -> logits) and D1/bs8
(the mel decoder, u -> mel). Systems: m2d (m2d-bench, fast backend), PyTorch 1.13 with 2
threads as frozen + optimize_for_inference TorchScript and as eager, and ONNX Runtime (CPU, via
Node, bench/ort/ort_bench.js; install with bench/setup.sh). m2d and ONNX Runtime run as
servers (m2d-bench --serve, bench/bench_serve.h) with their models loaded once, and every round
runs each case's blocks of all systems back to back, so that a noisy host slows both sides of a
ratio alike; each figure is the best and the median of all timed runs of all rounds, and the
per-round column shows how far one round's ratio can stray. One random paper-configuration
model (tools/m2d_torch.py randomize_, converted with tools/convert.py) feeds every system. Run
with Debian's OpenBLAS installed (libopenblas0-pthread) for the stronger PyTorch.
--precision bf16 adds m2d loaded for bf16 (m2d-bench --serve --precision bf16, docs/precision.md)
and PyTorch eager under torch.autocast("cpu", dtype=torch.bfloat16) (oneDNN's AVX-512 BF16
kernels), each case's blocks next to m2d's fp32 ones, and the ratios m2d-bf16/m2d and
m2d-bf16/torch-bf16. --precision int8 adds m2d on an int8 copy of the model (m2d-convert
quantize, calibrated on PHRASES.npy, e.g. a corpus song's m2d-analyze --phrase-tensors) and the
ratio m2d-int8/m2d; with --onednn-build (a build configured with -DM2D_WITH_ONEDNN=ON) also
the same int8 file through oneDNN's int8 convolutions (m2d-bench --backend onednn --precision
int8: the convolutions m2d runs in int8 go to oneDNN's int8 primitives, the rest as m2d runs
them) and the ratio m2d-int8/onednn-int8. --no-ort leaves ONNX Runtime out (where
bench/setup.sh has not run).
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

# How long each system's idle threads go on spinning after a run, measured here from their CPU
# time in /proc/PID/task/*/stat: m2d-bench's none (under 10 ms), ONNX Runtime's ~30 ms, PyTorch's
# ~100 ms (OpenBLAS's threads wait 2^28 cycles before they sleep). The next block waits 2.5 times
# that: while they spin they hold a core, and a batch-1 m2d block behind a PyTorch block ran at
# 28-32 ms a phrase instead of 5.5 (17 of 240 runs after a 20 ms pause, none after 250 ms).
SPIN_AFTER_MS = {"onnxruntime": 30, "torch-frozen": 100, "torch-eager": 100, "torch-bf16": 100}


class EP(torch.nn.Module):
    def __init__(self, m):
        super().__init__()
        self.encoder, self.predictor = m.encoder, m.predictor

    def forward(self, x):
        return self.predictor(self.encoder(x)[1])


class Autocast(torch.nn.Module):
    """The module under CPU bf16 autocast: convolutions and linears in bf16 (oneDNN), the rest fp32."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        with torch.autocast("cpu", dtype=torch.bfloat16):
            return self.net(x)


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


class Server:
    """A peer in its own process that times its cases on request: m2d-bench --serve and
    bench/ort/ort_bench.js speak the same line protocol (bench/bench_serve.h)."""

    def __init__(self, label, cmd, cwd=None):
        self.label = label
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=cwd)
        self.names = self._reply()["ready"]

    def _reply(self):
        line = self.proc.stdout.readline()
        if not line:
            sys.exit(f"compare.py: {self.label} stopped (exit status {self.proc.wait()})")
        reply = json.loads(line)
        if "error" in reply:
            sys.exit(f"compare.py: {self.label}: {reply['error']}")
        return reply

    def time(self, name, repeat, warmup):
        """ms per phrase of `repeat` timed runs after `warmup` untimed ones."""
        self.proc.stdin.write(f"{name} {repeat} {warmup}\n")
        self.proc.stdin.flush()
        return self._reply()["samples_ms"]

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


class TorchPeer:
    """PyTorch in this process, with the servers' interface."""

    def __init__(self, fns):
        self.fns = fns  # case -> (module, input)

    def time(self, case, repeat, warmup):
        fn, x = self.fns[case]
        return [t / x.shape[0] for t in time_torch(fn, x, repeat, warmup)]

    def close(self):
        pass


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--repeat", type=int, default=2, help="timed runs per case, system and round")
    ap.add_argument("--warmup", type=int, default=1,
                    help="untimed runs before each block of timed ones, the same for every system")
    ap.add_argument("--settle", type=int, default=5,
                    help="untimed runs of every case and system before the first round (ONNX Runtime and "
                         "PyTorch plan and allocate during their first runs)")
    ap.add_argument("--gap-ms", type=float, default=20,
                    help="the least pause before each block (after ONNX Runtime and PyTorch blocks, longer: "
                         "SPIN_AFTER_MS)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"), help="build folder with bin/m2d-bench")
    ap.add_argument("--out", help="write every sample and the summary as JSON")
    ap.add_argument("--no-eager", action="store_true", help="skip PyTorch eager (the slowest peer)")
    ap.add_argument("--no-ort", action="store_true", help="leave ONNX Runtime out")
    ap.add_argument("--cases", help="comma-separated subset of " + ",".join(f"{n}/bs{b}" for n, b in CASES))
    ap.add_argument("--precision", choices=["bf16", "int8"],
                    help="also m2d in this precision (bf16: and PyTorch under autocast)")
    ap.add_argument("--calibration", help="--precision int8: the phrases [N,1,128,128] .npy to quantise on")
    ap.add_argument("--onednn-build", help="--precision int8: a build with -DM2D_WITH_ONEDNN=ON, for the oneDNN int8 peer")
    args = ap.parse_args(argv)
    if args.cases:
        wanted = args.cases.split(",")
        unknown = [c for c in wanted if c not in [f"{n}/bs{b}" for n, b in CASES]]
        if unknown:
            ap.error(f"--cases: unknown {','.join(unknown)}")
        CASES[:] = [(n, b) for n, b in CASES if f"{n}/bs{b}" in wanted]
    if args.precision == "int8" and not args.calibration:
        ap.error("--precision int8 needs --calibration PHRASES.npy")
    if args.onednn_build and args.precision != "int8":
        ap.error("--onednn-build goes with --precision int8")
    if args.onednn_build and not os.path.exists(os.path.join(args.onednn_build, "bin", "m2d-bench")):
        ap.error(f"--onednn-build: {args.onednn_build}/bin/m2d-bench not found")
    if args.rounds < 1 or args.repeat < 1 or args.warmup < 0 or args.settle < 1 or args.threads < 1:
        ap.error("--rounds, --repeat, --settle and --threads must be at least 1, --warmup at least 0")

    bench = os.path.join(args.build, "bin", "m2d-bench")
    if not os.path.exists(bench):
        sys.exit(f"compare.py: {bench} not found (build m2d-bench, or pass --build)")
    node_dir = os.path.join(HERE, "ort")
    if not args.no_ort and not os.path.isdir(os.path.join(node_dir, "node_modules", "onnxruntime-node")):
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
    frozen, eager, autocast, onnx_cases = {}, {}, {}, []
    for net, batch in CASES:
        case = f"{net}/bs{batch}"
        x = inputs(net, batch)
        with torch.no_grad():
            traced = torch.jit.trace(nets[net], x)
            frozen[case] = (torch.jit.optimize_for_inference(torch.jit.freeze(traced.eval())), x)
        eager[case] = (nets[net], x)
        autocast[case] = (Autocast(nets[net]).eval(), x)
        if args.no_ort:
            continue
        path = os.path.join(tmp, f"{net}_bs{batch}.onnx")
        torch.onnx.export(nets[net], x, path, opset_version=13, input_names=["x"], output_names=["y"])
        dims = ",".join(str(d) for d in x.shape[1:])
        onnx_cases.append(f"{case}={path}:x:{batch}:{dims}")

    # m2d's entries are named graph/CASE; the others take CASE itself.
    peers = {"m2d": Server("m2d-bench", [bench, "--serve", "--model", m2dw, "--threads", str(args.threads)])}
    if args.precision:
        lp_model = m2dw
        if args.precision == "int8":
            lp_model = os.path.join(tmp, "model.int8.m2dw")
            subprocess.run([os.path.join(os.path.dirname(bench), "m2d-convert"), "quantize", m2dw, lp_model,
                            "--calibration", args.calibration], check=True, stdout=subprocess.DEVNULL)
        peers["m2d-" + args.precision] = Server("m2d-bench", [bench, "--serve", "--model", lp_model, "--threads",
                                                              str(args.threads), "--precision", args.precision])
        if args.onednn_build:
            peers["onednn-int8"] = Server("m2d-bench", [os.path.join(args.onednn_build, "bin", "m2d-bench"), "--serve",
                                                        "--model", lp_model, "--threads", str(args.threads),
                                                        "--precision", "int8", "--backend", "onednn"])
    if not args.no_ort:
        peers["onnxruntime"] = Server("ort_bench.js", ["node", os.path.join(node_dir, "ort_bench.js"), "--threads",
                                                       str(args.threads)] + onnx_cases, cwd=node_dir)
    peers["torch-frozen"] = TorchPeer(frozen)
    if not args.no_eager:
        peers["torch-eager"] = TorchPeer(eager)
    if args.precision == "bf16":
        peers["torch-" + args.precision] = TorchPeer(autocast)
    systems = list(peers)

    last = [None]  # the system of the previous block

    def run(system, case, repeat, warmup):
        time.sleep(max(args.gap_ms, 2.5 * SPIN_AFTER_MS.get(last[0], 0)) * 1e-3)
        last[0] = system
        name = f"graph/{case}" if system.startswith("m2d") else f"graph/{case}/onednn" if system == "onednn-int8" else case
        return peers[system].time(name, repeat, warmup)

    def fma_peak():
        """m2d-bench's FMA peak (GFLOP/s, the threads of the run): how busy the host is now."""
        out = subprocess.run([bench, "--json", "--filter", "^peak", "--threads", str(args.threads), "--repeat", "9"],
                             check=True, capture_output=True, text=True).stdout
        return json.loads(out)[0]["gflops"]

    peak_before = fma_peak()
    samples = {}  # (system, case) -> [ms per phrase]
    blocks = {}   # (system, case) -> [median of each round's block]
    try:
        for net, batch in CASES:
            for s in systems:
                run(s, f"{net}/bs{batch}", 1, max(args.settle - 1, 0))
        # Round r runs every case in turn, each case's blocks back to back: m2d's and ONNX Runtime's
        # next to each other, in turns first, then PyTorch's. A block is milliseconds to half a
        # second, so a noisy host's bursts (seconds) fall on the two sides of the ratio alike.
        for r in range(args.rounds):
            pair = [s for s in ("m2d", "m2d-" + str(args.precision), "onednn-int8", "onnxruntime") if s in peers]
            if r % 2:
                pair.reverse()
            for net, batch in CASES:
                case = f"{net}/bs{batch}"
                for s in pair + [s for s in systems if s not in pair]:
                    ms = run(s, case, args.repeat, args.warmup)
                    samples.setdefault((s, case), []).extend(ms)
                    blocks.setdefault((s, case), []).append(statistics.median(ms))
            print(f"round {r + 1}/{args.rounds} done", file=sys.stderr)
    finally:
        for p in peers.values():
            p.close()

    summary = {"fma_peak_gflops": [peak_before, fma_peak()]}
    print(f"ms per phrase, {args.threads} threads, {args.rounds} rounds x {args.repeat} runs, each block after "
          f"{args.warmup} warm-up (best / median); FMA peak {summary['fma_peak_gflops'][0]:.0f} GFLOP/s before, "
          f"{summary['fma_peak_gflops'][1]:.0f} after (an idle machine: 500-580)")
    torches = [s for s in systems if s.startswith("torch")]
    ort = "onnxruntime" in peers
    lp = "m2d-" + args.precision if args.precision else None
    lp_peer = f"torch-{args.precision}" if f"torch-{args.precision}" in peers else \
        "onednn-int8" if "onednn-int8" in peers else None
    extra = [f"{lp}/m2d (median)", f"{lp}/m2d per round (min-max)"] + ([f"{lp}/{lp_peer} (median)"] if lp_peer else []) \
        if lp else []
    print("| case | " + " | ".join(systems) + (" | m2d/ORT (median) | m2d/ORT per round (min-max)" if ort else "") +
          " | " + " | ".join([f"m2d/{s} (median)" for s in torches] + extra) + " |")
    print("|---" * (len(systems) + 1 + (2 if ort else 0) + len(torches) + len(extra)) + "|")
    for net, batch in CASES:
        case = f"{net}/bs{batch}"
        cells = []
        for s in systems:
            v = samples[(s, case)]
            summary[f"{s}/{case}"] = {"best": min(v), "median": statistics.median(v)}
            cells.append(f"{min(v):.2f} / {statistics.median(v):.2f}")
        m = summary[f"m2d/{case}"]["median"]
        ort_cells = ""
        if ort:
            ratio_ort = m / summary[f"onnxruntime/{case}"]["median"]
            per_round = [a / b for a, b in zip(blocks[("m2d", case)], blocks[("onnxruntime", case)])]
            summary[f"m2d/onnxruntime/{case}/per_round"] = per_round
            ort_cells = f" | {ratio_ort:.2f} | {min(per_round):.2f}-{max(per_round):.2f}"
        ratios = [f"{m / summary[f'{s}/{case}']['median']:.2f}" for s in torches]
        if lp:
            m_lp = summary[f"{lp}/{case}"]["median"]
            lp_round = [a / b for a, b in zip(blocks[(lp, case)], blocks[("m2d", case)])]
            summary[f"{lp}/m2d/{case}"] = {"median": m_lp / m, "per_round": lp_round}
            ratios += [f"{m_lp / m:.2f}", f"{min(lp_round):.2f}-{max(lp_round):.2f}"]
            if lp_peer:
                summary[f"{lp}/{lp_peer}/{case}"] = m_lp / summary[f"{lp_peer}/{case}"]["median"]
                ratios.append(f"{summary[f'{lp}/{lp_peer}/{case}']:.2f}")
        print(f"| {case} | " + " | ".join(cells) + ort_cells + " | " + " | ".join(ratios) + " |")
    if args.out:
        partial = args.out + ".partial"  # renamed when complete: never a half-written file
        with open(partial, "w") as f:
            json.dump({"summary": summary, "samples": {f"{s}/{c}": v for (s, c), v in samples.items()}}, f, indent=1)
        os.replace(partial, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
