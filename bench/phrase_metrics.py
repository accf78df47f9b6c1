#!/usr/bin/python3
"""Melody, structure and phrase metrics of m2d-analyze on the corpus, with Essentia's Melodia
as the melody baseline, measured in the same run (issue 5).

  structure  fragment boundaries vs the librosa fixtures' seg_bound_times (k = 5): hit rate
             (precision, recall, F) within 3 s and 0.5 s, mir_eval.segment.detection, first and
             last boundary trimmed (they are the song's ends in both)
  melody     vs <clip>.melody.csv: raw pitch accuracy (50 cents), raw chroma accuracy, voicing
             recall, voicing false alarm, overall accuracy (mir_eval.melody.evaluate), for m2d
             and for Essentia PredominantPitchMelodia with its defaults (essentia.js in node,
             fed the clip's native-rate mono samples)
  phrases    on the MIDI renders: share of phrase starts (the song start excluded) within 70 ms
             of a true downbeat; phrase lengths in beats; end reasons
  speed      m2d-analyze --phrase-tensors on 3-minute songs, median of runs: wall and CPU time

usage: bench/phrase_metrics.py --corpus DIR [--build build] [--no-essentia]
       [--runs 5] [--json OUT.json] [--analyze-args "--segment-types 0"]
Needs python3-mir-eval and python3-soundfile (scripts/install-deps.sh) and, for the baseline,
`npm install --prefix bench` (essentia.js into bench/node_modules).
"""
import argparse
import glob
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

import mir_eval
import numpy as np
import soundfile as sf

HERE = os.path.dirname(os.path.abspath(__file__))
SKIP_STRUCTURE = {"edge_silence_2s", "edge_short_0p5s"}  # the fixtures have no segmentation


def audio_of(corpus, clip):
    for ext in (".flac", ".ogg", ".wav"):
        p = os.path.join(corpus, clip + ext)
        if os.path.exists(p):
            return p
    raise FileNotFoundError(clip)


def analyze(binary, audio, out_json, extra=()):
    subprocess.run([binary, audio, "--json", out_json, *extra], check=True)
    with open(out_json) as f:
        return json.load(f)


def intervals(bounds):
    b = np.asarray(bounds, dtype=float)
    return np.stack([b[:-1], b[1:]], axis=1)


def structure_metrics(res, fix):
    ref = np.asarray(fix["seg_bound_times"], dtype=float)
    est = [f["start"] for f in res["fragments"]] + [res["fragments"][-1]["end"]]
    if len(ref) < 2 or len(est) < 2:
        return None
    ref_i, est_i = intervals(ref), intervals(est)
    # detect() needs both to span the same range: stretch the outer edges to the song's.
    lo, hi = 0.0, max(ref_i[-1, 1], est_i[-1, 1])
    ref_i[0, 0], est_i[0, 0], ref_i[-1, 1], est_i[-1, 1] = lo, lo, hi, hi
    out = {}
    for w in (3.0, 0.5):
        p, r, f = mir_eval.segment.detection(ref_i, est_i, window=w, trim=True)
        out[f"P@{w:g}"], out[f"R@{w:g}"], out[f"F@{w:g}"] = p, r, f
    out["n_ref"], out["n_est"] = len(ref) - 2, len(est) - 2
    return out


def melody_metrics(ref_csv, est_t, est_f):
    g = np.loadtxt(ref_csv, delimiter=",", skiprows=1)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = mir_eval.melody.evaluate(g[:, 0], g[:, 1], np.asarray(est_t), np.asarray(est_f))
    return {"RPA": r["Raw Pitch Accuracy"], "RCA": r["Raw Chroma Accuracy"], "VR": r["Voicing Recall"],
            "VFA": r["Voicing False Alarm"], "OA": r["Overall Accuracy"]}


def essentia_melody(audio, work):
    y, sr = sf.read(audio, dtype="float32", always_2d=True)
    raw = os.path.join(work, os.path.basename(audio) + ".f32")
    y.mean(axis=1).astype(np.float32).tofile(raw)
    p = subprocess.run(["node", os.path.join(HERE, "essentia_melodia.js"), raw, str(sr)], check=True,
                       capture_output=True, text=True)
    d = json.loads(p.stdout)
    pitch = np.asarray(d["pitch"], dtype=float)
    return np.arange(len(pitch)) * d["hop_seconds"], pitch, d["ms"] / 1000.0


def downbeat_share(res, gt, tol=0.07):
    downs = np.asarray(gt["downbeats"], dtype=float)
    starts = [p["start"] for p in res["phrases"][1:]]
    if not starts or len(downs) == 0:
        return None, 0
    hits = sum(np.min(np.abs(downs - s)) <= tol for s in starts)
    return hits / len(starts), len(starts)


def timed_runs(binary, audio, work, runs):
    walls, cpus = [], []
    for i in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([binary, audio, "--json", os.path.join(work, "speed.json"),
                        "--phrase-tensors", os.path.join(work, "speed.npy")], check=True)
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return statistics.median(walls), statistics.median(cpus)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=os.path.join(HERE, "..", "build"))
    ap.add_argument("--corpus", required=True, help="the audio corpus folder (tests/data/README.md)")
    ap.add_argument("--no-essentia", action="store_true")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--json", help="also write every number here")
    ap.add_argument("--analyze-args", default="", help="extra m2d-analyze options, e.g. '--segment-types 0'")
    a = ap.parse_args()
    binary = os.path.join(a.build, "bin", "m2d-analyze")
    if not os.access(binary, os.X_OK):
        sys.exit(f"phrase_metrics: {binary} not built (cmake --build {a.build} --target m2d-analyze)")
    clips = sorted(os.path.basename(p)[: -len(".ref.npz")] for p in glob.glob(os.path.join(a.corpus, "*.ref.npz")))
    report = {"structure": {}, "melody": {}, "essentia": {}, "phrases": {}, "speed": {}}
    with tempfile.TemporaryDirectory() as work:
        results = {}
        for clip in clips:
            results[clip] = analyze(binary, audio_of(a.corpus, clip), os.path.join(work, clip + ".json"),
                                    a.analyze_args.split())

        print("== structure: m2d fragments vs librosa fixture boundaries (k = 5)")
        print(f"{'clip':26s} {'ref':>4s} {'est':>4s} {'P@3':>6s} {'R@3':>6s} {'F@3':>6s} {'F@0.5':>6s}")
        for clip in clips:
            if clip in SKIP_STRUCTURE:
                continue
            with np.load(os.path.join(a.corpus, clip + ".ref.npz")) as z:
                fix = {"seg_bound_times": z["seg_bound_times"]}
            m = structure_metrics(results[clip], fix)
            if m is None:
                continue
            report["structure"][clip] = m
            print(f"{clip:26s} {m['n_ref']:4d} {m['n_est']:4d} {m['P@3']:6.3f} {m['R@3']:6.3f} {m['F@3']:6.3f} {m['F@0.5']:6.3f}")
        s = report["structure"].values()
        for key in ("P@3", "R@3", "F@3", "F@0.5"):
            report["structure"].setdefault("_mean", {})[key] = float(np.mean([m[key] for m in s if key in m]))
        mm = report["structure"]["_mean"]
        print(f"{'mean':26s} {'':4s} {'':4s} {mm['P@3']:6.3f} {mm['R@3']:6.3f} {mm['F@3']:6.3f} {mm['F@0.5']:6.3f}")

        mel_clips = [c for c in clips if os.path.exists(os.path.join(a.corpus, c + ".melody.csv"))]
        ess = {}
        if not a.no_essentia:
            with ThreadPoolExecutor(max_workers=2) as pool:
                futs = {c: pool.submit(essentia_melody, audio_of(a.corpus, c), work) for c in mel_clips}
                ess = {c: f.result() for c, f in futs.items()}
        print("\n== melody vs ground truth (mir_eval): m2d | Essentia PredominantPitchMelodia (defaults)")
        print(f"{'clip':26s} {'RPA':>6s} {'RCA':>6s} {'VR':>6s} {'VFA':>6s} {'OA':>6s} | {'RPA':>6s} {'RCA':>6s} {'VR':>6s} {'VFA':>6s} {'OA':>6s}")
        for clip in mel_clips:
            r = results[clip]["melody"]
            est_f = np.where(np.asarray(r["voiced"]) > 0, r["f0_hz"], -np.asarray(r["f0_hz"]))
            m = melody_metrics(os.path.join(a.corpus, clip + ".melody.csv"), r["times"], est_f)
            report["melody"][clip] = m
            line = f"{clip:26s} " + " ".join(f"{m[k]:6.3f}" for k in ("RPA", "RCA", "VR", "VFA", "OA"))
            if clip in ess:
                t, p, secs = ess[clip]
                e = melody_metrics(os.path.join(a.corpus, clip + ".melody.csv"), t, p)
                e["seconds"] = secs
                report["essentia"][clip] = e
                line += " | " + " ".join(f"{e[k]:6.3f}" for k in ("RPA", "RCA", "VR", "VFA", "OA"))
            print(line)
        for name in ("melody", "essentia"):
            vals = [v for k, v in report[name].items() if not k.startswith("_")]
            if vals:
                report[name]["_mean"] = {k: float(np.mean([v[k] for v in vals])) for k in ("RPA", "RCA", "VR", "VFA", "OA")}
        line = f"{'mean':26s} " + " ".join(f"{report['melody']['_mean'][k]:6.3f}" for k in ("RPA", "RCA", "VR", "VFA", "OA"))
        if report["essentia"]:
            line += " | " + " ".join(f"{report['essentia']['_mean'][k]:6.3f}" for k in ("RPA", "RCA", "VR", "VFA", "OA"))
        print(line)

        print("\n== phrases on the MIDI renders: starts within 70 ms of a true downbeat")
        tot_hit, tot_n = 0, 0
        for clip in clips:
            gt_path = os.path.join(a.corpus, clip + ".gt.json")
            if not clip.startswith("midi_") or not os.path.exists(gt_path):
                continue
            with open(gt_path) as f:
                gt = json.load(f)
            share, n = downbeat_share(results[clip], gt)
            lens = [len(p["beats"]) for p in results[clip]["phrases"]]
            why = {}
            for p in results[clip]["phrases"]:
                why[p["end_reason"]] = why.get(p["end_reason"], 0) + 1
            report["phrases"][clip] = {"downbeat_share": share, "starts": n, "beats": lens, "end_reasons": why}
            if share is not None:
                tot_hit += share * n
                tot_n += n
            print(f"{clip:26s} {share if share is not None else float('nan'):6.3f} of {n:3d} starts; beats {lens}; {why}")
        report["phrases"]["_pooled_downbeat_share"] = tot_hit / tot_n if tot_n else None
        print(f"{'pooled':26s} {tot_hit / tot_n if tot_n else float('nan'):6.3f} of {tot_n} starts")

        print(f"\n== speed: m2d-analyze --phrase-tensors on 3-minute songs, median of {a.runs} runs")
        songs = []
        make_song = os.path.join(HERE, "make_song.py")
        if os.path.exists(make_song):
            p = os.path.join(work, "synthetic_44k_stereo.wav")
            subprocess.run([sys.executable, make_song, p, "180"], check=True)
            songs.append(("synthetic 44.1 kHz stereo (bench/make_song.py)", p))
        y, sr = sf.read(os.path.join(a.corpus, "librosa_fishin.ogg"), dtype="float32")
        p = os.path.join(work, "fishin_180s.wav")
        sf.write(p, np.concatenate([y, y])[: 180 * sr], sr, subtype="PCM_16")
        songs.append(("librosa_fishin looped, 22.05 kHz mono", p))
        for name, path in songs:
            wall, cpu = timed_runs(binary, path, work, a.runs)
            report["speed"][name] = {"wall_s": wall, "cpu_s": cpu}
            print(f"{name:48s} wall {wall:6.3f} s   cpu {cpu:6.3f} s")
        print(f"(load average now: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(report, f, indent=1, default=float)


if __name__ == "__main__":
    main()
