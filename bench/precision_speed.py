#!/usr/bin/python3
"""bf16 against fp32, E+P per phrase, in alternating runs of m2d-bench (docs/precision.md).

    bench/precision_speed.py [--bin build/bin] [--runs 7] [--repeat 5] [--threads 1]
                             [--precision bf16] [--baseline-bin OTHER/bin]

Runs `m2d-bench --precision fp32` and `--precision P` one after the other, --runs times, on the
graph entries graph/EP/bs1 and graph/EP/bs8 (the random paper-configuration model), with the
thread's CPU clock at one thread (--cpu-clock: other processes then slow both sides of a pair
alike) or the wall clock at more. Prints, per case, the median of the runs' medians (ms per phrase) for
each side, their ratio, and the range of the pairs' ratios. --baseline-bin adds a third side,
another build's m2d-bench in precision P, in the same rotation (before / after a change).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = ["graph/EP/bs1", "graph/EP/bs8"]


def bench(binary, precision, a):
    cmd = [os.path.join(binary, "m2d-bench"), "--precision", precision, "--threads", str(a.threads),
           "--repeat", str(a.repeat), "--filter", "graph/EP/bs(1|8)$", "--json"]
    if a.threads == 1:
        cmd.append("--cpu-clock")
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        sys.exit(f"precision_speed: {' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    return {e["name"]: e["ms"] for e in json.loads(r.stdout) if e["name"] in CASES}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default=os.path.join(REPO, "build", "bin"))
    ap.add_argument("--baseline-bin", help="another build's bin folder, run in --precision too")
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per entry in each m2d-bench call")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--precision", default="bf16")
    a = ap.parse_args()
    sides = [("fp32", a.bin, "fp32"), (a.precision, a.bin, a.precision)]
    if a.baseline_bin:
        sides.append((a.precision + " baseline", a.baseline_bin, a.precision))
    got = {label: {c: [] for c in CASES} for label, _, _ in sides}
    for i in range(a.runs):
        for label, binary, precision in sides:
            for c, ms in bench(binary, precision, a).items():
                got[label][c].append(ms)
        print(f"run {i + 1}/{a.runs} done", file=sys.stderr, flush=True)
    clock = "thread CPU time" if a.threads == 1 else "wall clock"
    print(f"ms per phrase, {a.threads} thread(s), {clock}, medians of {a.runs} alternating runs")
    head = " | ".join(label for label, _, _ in sides)
    print(f"| case | {head} | {a.precision} / fp32 | per pair |" + (f" {a.precision} / baseline |" if a.baseline_bin else ""))
    print("|---" * (len(sides) + 3 + bool(a.baseline_bin)) + "|")
    for c in CASES:
        med = {label: statistics.median(got[label][c]) for label, _, _ in sides}
        pairs = [lp / f for lp, f in zip(got[a.precision][c], got["fp32"][c])]
        row = " | ".join(f"{med[label]:.2f}" for label, _, _ in sides)
        line = f"| {c[6:]} | {row} | **{med[a.precision] / med['fp32']:.2f}** | {min(pairs):.2f}-{max(pairs):.2f} |"
        if a.baseline_bin:
            line += f" {med[a.precision] / med[a.precision + ' baseline']:.2f} |"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
