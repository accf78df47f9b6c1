#!/usr/bin/env python3
"""Beats and bars of both trackers against MIDI ground truth (docs/beats.md, docs/benchmarks.md).

For every song with a <name>.gt.json beside its audio (the development set of
tools/corpus/build_devset.py, the corpus's midi_*.flac), runs m2d-analyze --beats m2d and
--beats librosa and prints, per tracker and per folder: beat F-measure, CMLt and AMLt (mir_eval,
its default 5 s trim), downbeat F-measure (+-70 ms), meter accuracy (beats per bar; librosa's
path has no meter tracker and assumes 4), and the share of phrase starts (after the first phrase,
which starts at 0 s by construction) within 70 ms of a true downbeat. For the m2d tracker it also
prints (to stderr) how well its tempo_confidence flags the songs tracked at a wrong metrical
level (the tempo more than 4 % from 60 / the median true beat interval).

Usage: /usr/bin/python3 bench/beat_metrics.py [--bin build/bin] [--per-song] [--jobs 2] [--trackers m2d,librosa] DIR_OR_GLOB...
  e.g. bench/beat_metrics.py devset 'CORPUS_DIR/midi_*.flac'"""
import glob
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor

import mir_eval
import numpy as np

WINDOW = 0.07


def songs(arg):
    if os.path.isdir(arg):
        paths = sorted(glob.glob(os.path.join(arg, "*.flac")) + glob.glob(os.path.join(arg, "*.wav")))
    else:
        paths = sorted(glob.glob(arg))
    return [p for p in paths if os.path.exists(os.path.splitext(p)[0] + ".gt.json")]


def analyze(binary, path, tracker, tmp):
    out = os.path.join(tmp, "%s.%s.json" % (os.path.basename(path), tracker))
    subprocess.run([binary, path, "--json", out, "--beats", tracker, "--threads", "1"], check=True,
                   stdout=subprocess.DEVNULL)
    with open(out) as f:
        return json.load(f)


def within(times, ref):
    ref = np.asarray(ref)
    if not len(times):
        return []
    return [bool(len(ref) and np.min(np.abs(ref - t)) <= WINDOW) for t in times]


def true_meter(gt):
    """Beats per bar: the dev set's "meter", else the corpus's first time signature (6/8 counts 2)."""
    if "meter" in gt:
        return gt["meter"]
    num, den = (int(v) for v in gt["time_signatures"][0][1].split("/"))
    return num // 3 if den == 8 and num in (6, 9, 12) else num


def score(gt, a):
    ref, est = np.asarray(gt["beats"]), np.asarray(a["beats"])
    rt, et = mir_eval.beat.trim_beats(ref), mir_eval.beat.trim_beats(est)
    f = mir_eval.beat.f_measure(rt, et)
    cmlc, cmlt, amlc, amlt = mir_eval.beat.continuity(rt, et)
    if "downbeats" in a:
        downs, meter = a["downbeats"], a["meter"]
    else:  # librosa path: every 4th beat from the first (what its phrase cutter assumes)
        downs, meter = list(est[::4]), 4
    db_f = mir_eval.onset.f_measure(np.asarray(gt["downbeats"]), np.asarray(downs), window=WINDOW)[0] if len(downs) else 0.0
    beats = a["beats"]
    starts = [beats[p["first_beat"]] for p in a["phrases"][1:] if p["first_beat"] < len(beats)]
    hits = within(starts, gt["downbeats"])
    truth = 60.0 / np.median(np.diff(ref)) if len(ref) > 1 else 0.0
    return {"F": f, "CMLt": cmlt, "AMLt": amlt, "downbeat F": db_f, "meter": float(meter == true_meter(gt)),
            "phrase@1": hits, "bpm": a["tempo"], "level right": truth > 0 and abs(a["tempo"] / truth - 1) < 0.04,
            "tempo confidence": a.get("tempo_confidence")}


def main():
    argv = sys.argv[1:]
    binary, per_song, jobs = "build/bin/m2d-analyze", False, 2
    if "--bin" in argv:
        i = argv.index("--bin"); binary = os.path.join(argv[i + 1], "m2d-analyze"); del argv[i:i + 2]
    if "--jobs" in argv:
        i = argv.index("--jobs"); jobs = int(argv[i + 1]); del argv[i:i + 2]
    trackers = ("m2d", "librosa")
    if "--trackers" in argv:
        i = argv.index("--trackers"); trackers = tuple(argv[i + 1].split(",")); del argv[i:i + 2]
    if "--per-song" in argv:
        argv.remove("--per-song"); per_song = True
    if not argv:
        sys.exit(__doc__)
    cols = ["F", "CMLt", "AMLt", "downbeat F", "meter", "phrase@1"]
    print("| set | tracker | songs | " + " | ".join(cols) + " |")
    print("|---|---|---|" + "---|" * len(cols))
    with tempfile.TemporaryDirectory() as tmp:
        for arg in argv:
            paths = songs(arg)
            if not paths:
                print("no songs with .gt.json in %s" % arg, file=sys.stderr)
                continue
            for tracker in trackers:
                with ThreadPoolExecutor(jobs) as ex:
                    results = list(ex.map(lambda p: analyze(binary, p, tracker, tmp), paths))
                rows = []
                for p, a in zip(paths, results):
                    with open(os.path.splitext(p)[0] + ".gt.json") as f:
                        gt = json.load(f)
                    s = score(gt, a)
                    rows.append(s)
                    if per_song:
                        print("  %-22s %-7s F %.3f CMLt %.3f AMLt %.3f dbF %.3f meter %s/%s bpm %.1f phrase@1 %d/%d" % (
                            os.path.basename(p), tracker, s["F"], s["CMLt"], s["AMLt"], s["downbeat F"],
                            a.get("meter", "-"), true_meter(gt), s["bpm"], sum(s["phrase@1"]), len(s["phrase@1"])), file=sys.stderr)
                hits = [h for r in rows for h in r["phrase@1"]]
                vals = [np.mean([r[c] for r in rows]) for c in cols[:-1]] + [np.mean(hits) if hits else 0.0]
                name = arg if len(arg) < 40 else "..." + arg[-37:]
                print("| %s | %s | %d | " % (name, tracker, len(rows)) + " | ".join("%.3f" % v for v in vals) + " |")
                rated = [r for r in rows if r["tempo confidence"] is not None]
                if rated:
                    wrong = sum(not r["level right"] for r in rated)
                    for t in (0.6, 0.8):
                        low = [r for r in rated if r["tempo confidence"] < t]
                        caught = sum(not r["level right"] for r in low)
                        print("  %s: %d of %d songs at a wrong level; tempo_confidence < %.1f on %d songs, %d of them wrong "
                              "(%d wrong above)" % (name, wrong, len(rated), t, len(low), caught, wrong - caught), file=sys.stderr)


if __name__ == "__main__":
    main()
