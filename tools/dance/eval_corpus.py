#!/usr/bin/python3
"""Dance-beat evaluation of m2d's dances against the two baselines on corpus songs.

usage: tools/dance/eval_corpus.py --model FILE [--library DIR] [--bin DIR] [--out DIR] (--corpus DIR | SONG...)

Runs m2d-infer on the songs (or every music clip of the --corpus folder, no edge cases),
then m2d-eval --choreography on each result, and prints a markdown table per song plus the mean
of beat coverage, hit rate and beat-align score for m2d, the random-phrase baseline and the
no-time-warp baseline. Songs m2d-infer could not handle are listed, not averaged.
"""
import argparse
import json
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
KEYS = ("beat_coverage", "beat_hit_rate", "beat_align_score")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True)
    ap.add_argument("--library", default=str(ROOT / "models" / "demo_library"))
    ap.add_argument("--bin", default=str(ROOT / "build" / "bin"))
    ap.add_argument("--out", default="/tmp/m2d_eval_corpus")
    ap.add_argument("--threads", default="2")
    ap.add_argument("--random-trials", default="10")
    ap.add_argument("--corpus", help="the audio corpus folder (tests/data/README.md); needed without SONGs")
    ap.add_argument("songs", nargs="*")
    a = ap.parse_args()
    if not a.songs and not a.corpus:
        ap.error("give the songs, or --corpus DIR for every music clip of the corpus")
    songs = a.songs or sorted(str(p) for p in pathlib.Path(a.corpus).iterdir()
                              if p.suffix in (".flac", ".ogg", ".wav") and not p.name.startswith("edge_"))
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    infer = subprocess.run([f"{a.bin}/m2d-infer", "--model", a.model, "--library", a.library, "--out-dir", str(out),
                            "--threads", a.threads] + songs, stderr=subprocess.PIPE, text=True)
    failed = [ln for ln in infer.stderr.splitlines() if ln.startswith("m2d-infer: ")]
    rows, sums, n = [], {k: {m: 0.0 for m in KEYS} for k in ("m2d", "random", "no_warp")}, 0
    for s in songs:
        js = out / (pathlib.Path(s).stem + ".json")
        if not js.exists():
            continue
        r = subprocess.run([f"{a.bin}/m2d-eval", "--choreography", str(js), "--random-trials", a.random_trials],
                           capture_output=True, text=True)
        if r.returncode:
            failed.append(r.stderr.strip())
            continue
        e = json.loads(r.stdout)
        res = {"m2d": e, "random": e["baselines"]["random"], "no_warp": e["baselines"]["no_warp"]}
        rows.append((pathlib.Path(s).stem, e["music_beats"], res))
        for k in res:
            for m in KEYS:
                sums[k][m] += res[k][m]
        n += 1
    print("| song | music beats | m2d cov / hit / BA | random cov / hit / BA | no-warp cov / hit / BA |")
    print("|---|---:|---|---|---|")
    for name, beats, res in rows:
        cells = [" / ".join(f"{res[k][m]:.3f}" for m in KEYS) for k in ("m2d", "random", "no_warp")]
        print(f"| {name} | {beats} | " + " | ".join(cells) + " |")
    if n:
        cells = [" / ".join(f"{sums[k][m] / n:.3f}" for m in KEYS) for k in ("m2d", "random", "no_warp")]
        print(f"| **mean of {n}** | | " + " | ".join(cells) + " |")
    for f in failed:
        print(f"\nfailed: {f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
