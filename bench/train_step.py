#!/usr/bin/python3
"""One predictor training step (forward, backward, Adam), C++ against PyTorch, in one run.

    /usr/bin/python3 bench/train_step.py [--bin build/bin] [--batch 64] [--threads 2] [--iters 30]

Runs `m2d-coascent --bench-step` (the C++ step of train/trainer.cpp on the paper-size
predictor) and the same step in PyTorch (tools/m2d_torch.py's Predictor, torch.optim.Adam,
torch.set_num_threads(threads)), and prints both medians and the ratio as JSON. Debian's torch
links the reference BLAS unless libopenblas0-pthread is installed (scripts/install-deps.sh
installs it); the BLAS torch found is printed with the result. On a machine shared with other
jobs run it with OMP_WAIT_POLICY=passive (both sides inherit it): spinning OpenMP teams on
oversubscribed cores make both numbers meaningless.
"""
import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tools"))


def torch_step_ms(batch, threads, iters, warmup, classes, optimizer):
    import torch
    from m2d_torch import M2DConfig, Predictor
    torch.set_num_threads(threads)
    torch.manual_seed(1)
    cfg = M2DConfig.paper()
    cfg.num_classes = classes
    net = Predictor(cfg).train()
    opt = (torch.optim.Adam(net.parameters(), lr=1e-3) if optimizer == "adam"
           else torch.optim.SGD(net.parameters(), lr=1e-2, momentum=0.9))
    u = torch.randn(batch, cfg.embed_dim)
    labels = torch.randint(0, classes, (batch,))
    loss_fn = torch.nn.CrossEntropyLoss()

    def step():
        opt.zero_grad(set_to_none=True)
        loss = loss_fn(net(u), labels)
        loss.backward()
        opt.step()
        return float(loss)

    for _ in range(warmup):
        step()
    times = []
    for _ in range(iters):
        t0 = time.perf_counter()
        step()
        times.append((time.perf_counter() - t0) * 1e3)
    times.sort()
    return times[len(times) // 2], times[0]


def blas_info():
    try:
        with open("/proc/self/maps") as f:
            libs = sorted({line.split()[-1] for line in f if "blas" in line.lower()})
        return [os.path.basename(p) for p in libs]
    except OSError:
        return []


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default=os.path.join(HERE, "..", "build", "bin"))
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--classes", type=int, default=1101)
    ap.add_argument("--optimizer", default="adam", choices=["adam", "sgd"])
    ap.add_argument("--rounds", type=int, default=3, help="alternate C++ and torch this many times")
    a = ap.parse_args()
    exe = os.path.join(a.bin, "m2d-coascent")
    cpp, tor = [], []
    for _ in range(a.rounds):
        out = subprocess.run([exe, "--bench-step", "--batch", str(a.batch), "--threads", str(a.threads),
                              "--iters", str(a.iters), "--warmup", str(a.warmup), "--classes", str(a.classes),
                              "--optimizer", a.optimizer],
                             check=True, capture_output=True, text=True).stdout
        cpp.append(json.loads(out)["median_ms"])
        tor.append(torch_step_ms(a.batch, a.threads, a.iters, a.warmup, a.classes, a.optimizer)[0])
    c, t = min(cpp), min(tor)
    print(json.dumps({"batch": a.batch, "threads": a.threads, "classes": a.classes, "optimizer": a.optimizer,
                      "cpp_ms": round(c, 3), "torch_ms": round(t, 3), "speedup": round(t / c, 3),
                      "cpp_runs_ms": [round(x, 3) for x in cpp], "torch_runs_ms": [round(x, 3) for x in tor],
                      "torch_blas": blas_info()}))


if __name__ == "__main__":
    main()
