#!/usr/bin/python3
"""How far bf16 or int8 inference is from fp32 on real songs (docs/precision.md).

    bench/precision_accuracy.py [--bin build/bin] [--precision bf16|int8] [--paper-seed 1] [--json OUT]
                                [--percentile P] [--percentile-only] [--min-cosine C] SONG [SONG...]

For every song: its phrase tensors (m2d-analyze --phrase-tensors), then
  * the demo model (models/demo.m2dw) in fp32 and in the precision asked for
    (m2d-infer --input-tensor): top-1 agreement of the logits, cosine of the embedding u;
  * a random paper-configuration model (tools/convert.py --random SEED, built once): cosine of u;
  * the demo model's choreography of the song (m2d-infer SONG, Viterbi): the share of phrases
    whose dance differs from fp32's.
int8 runs quantised copies of both models (m2d-convert quantize), calibrated on the phrases of
songs other than the one measured: the songs are split in two folds (even and odd positions in
the argument list), and each fold's songs run on the models calibrated on the other fold's
phrases (with a single song, on its own phrases, which the output says).
Prints one line per song and the totals, with the issue's thresholds (top-1 >= 99 % bf16, 97 %
int8; u cosine >= 0.9995 bf16, 0.995 int8, on both models; <= 5 % of phrases with another dance
per song). Exit status 1 when a threshold is missed, so the script doubles as a check.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
THRESHOLDS = {"bf16": {"top1": 0.99, "cos": 0.9995, "viterbi": 0.05},
              "int8": {"top1": 0.97, "cos": 0.995, "viterbi": 0.05}}


def run(cmd):
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        sys.exit(f"precision_accuracy: {' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    return r


def infer_tensor(bin_dir, model, x_path, precision, out_dir):
    run([os.path.join(bin_dir, "m2d-infer"), "--model", model, "--input-tensor", x_path, "--output-dir", out_dir,
         "--precision", precision, "--threads", "2"])
    return np.load(os.path.join(out_dir, "logits.npy")), np.load(os.path.join(out_dir, "u.npy"))


def cosines(a, b):
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    return (a * b).sum(1) / np.sqrt((a * a).sum(1) * (b * b).sum(1))


def choreography_ids(bin_dir, song, precision, out_dir, model=None):
    run([os.path.join(bin_dir, "m2d-infer"), song, "--out-dir", out_dir, "--precision", precision, "--threads", "2"]
        + (["--model", model] if model else []))
    name = os.path.splitext(os.path.basename(song))[0]
    with open(os.path.join(out_dir, name + ".json")) as f:
        doc = json.load(f)
    return [p["dance_id"] for p in doc["phrases"]]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("songs", nargs="+")
    ap.add_argument("--bin", default=os.path.join(REPO, "build", "bin"))
    ap.add_argument("--precision", default="bf16", choices=sorted(THRESHOLDS))
    ap.add_argument("--paper-seed", type=int, default=1, help="seed of the random paper-configuration model")
    ap.add_argument("--json", help="also write the figures here")
    ap.add_argument("--percentile", type=float, default=None, help="int8: m2d-convert quantize --percentile")
    ap.add_argument("--percentile-only", action="store_true", help="int8: m2d-convert quantize --percentile-only")
    ap.add_argument("--min-cosine", type=float, default=None, help="int8: m2d-convert quantize --min-cosine")
    a = ap.parse_args()
    demo = os.path.join(REPO, "models", "demo.m2dw")
    th = THRESHOLDS[a.precision]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        paper = os.path.join(tmp, "paper.m2dw")
        run(["/usr/bin/python3", os.path.join(REPO, "tools", "convert.py"), "--random", str(a.paper_seed), paper])
        names, x_paths = [], []
        for song in a.songs:
            name = os.path.splitext(os.path.basename(song))[0]
            x_path = os.path.join(tmp, name + ".phrases.npy")
            run([os.path.join(a.bin, "m2d-analyze"), song, "--json", os.path.join(tmp, name + ".analysis.json"),
                 "--phrase-tensors", x_path])
            names.append(name)
            x_paths.append(x_path)
        # int8: per fold, both models quantised on the other fold's phrases.
        lowp = {}  # (fold, label) -> model file the low precision runs
        for fold in (0, 1):
            for label, model in (("demo", demo), ("paper", paper)):
                lowp[fold, label] = model
            if a.precision != "int8":
                continue
            others = [x for i, x in enumerate(x_paths) if i % 2 != fold] or x_paths
            if len(x_paths) == 1:
                print("precision_accuracy: one song: calibrating on its own phrases", flush=True)
            cal = os.path.join(tmp, f"calibration{fold}.npy")
            np.save(cal, np.concatenate([np.load(x) for x in others]))
            for label, model in (("demo", demo), ("paper", paper)):
                q = os.path.join(tmp, f"{label}.int8.{fold}.m2dw")
                run([os.path.join(a.bin, "m2d-convert"), "quantize", model, q, "--calibration", cal]
                    + (["--percentile", str(a.percentile)] if a.percentile else [])
                    + (["--percentile-only"] if a.percentile_only else [])
                    + (["--min-cosine", str(a.min_cosine)] if a.min_cosine else []))
                lowp[fold, label] = q
        for i, song in enumerate(a.songs):
            name, x_path, fold = names[i], x_paths[i], i % 2
            n = int(np.load(x_path, mmap_mode="r").shape[0])
            row = {"song": name, "phrases": n}
            for label, model in (("demo", demo), ("paper", paper)):
                d32, dlp = os.path.join(tmp, name + label + "32"), os.path.join(tmp, name + label + "lp")
                l32, u32 = infer_tensor(a.bin, model, x_path, "fp32", d32)
                llp, ulp = infer_tensor(a.bin, lowp[fold, label], x_path, a.precision, dlp)
                c = cosines(u32, ulp)
                row[label + "_cos_min"] = float(c.min())
                row[label + "_cos_mean"] = float(c.mean())
                if label == "demo":
                    row["top1_agree"] = int((l32.argmax(1) == llp.argmax(1)).sum())
            c32 = choreography_ids(a.bin, song, "fp32", os.path.join(tmp, name + "c32"))
            clp = choreography_ids(a.bin, song, a.precision, os.path.join(tmp, name + "clp"),
                                   lowp[fold, "demo"] if a.precision == "int8" else None)
            row["viterbi_phrases"] = len(c32)
            row["viterbi_differ"] = sum(int(p != q) for p, q in zip(c32, clp)) + abs(len(c32) - len(clp))
            rows.append(row)
            print(f"{name:28s} phrases {n:4d}  top-1 {row['top1_agree']}/{n}  u cos demo min {row['demo_cos_min']:.6f}"
                  f"  paper min {row['paper_cos_min']:.6f}  viterbi differs {row['viterbi_differ']}/{row['viterbi_phrases']}",
                  flush=True)
    total = sum(r["phrases"] for r in rows)
    top1 = sum(r["top1_agree"] for r in rows) / max(total, 1)
    cos_demo = min(r["demo_cos_min"] for r in rows)
    cos_paper = min(r["paper_cos_min"] for r in rows)
    worst_song = max(r["viterbi_differ"] / max(r["viterbi_phrases"], 1) for r in rows)
    ok = top1 >= th["top1"] and cos_demo >= th["cos"] and cos_paper >= th["cos"] and worst_song <= th["viterbi"]
    summary = {"precision": a.precision, "songs": len(rows), "phrases": total, "top1_agreement": top1,
               "u_cosine_min_demo": cos_demo, "u_cosine_min_paper": cos_paper,
               "viterbi_differ_worst_song": worst_song, "thresholds": th, "pass": ok}
    print(json.dumps(summary, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"summary": summary, "songs": rows}, f, indent=1)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
