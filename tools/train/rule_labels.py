#!/usr/bin/python3
"""The demo's rule-based choreographer, and the phrase sets it labels.

There are no choreographers here, so the demo's labels come from a fixed rule (docs/demo.md).
For a music phrase m and a dance phrase d of the library the rule's cost is

    cost(m, d) = length + 2 |q_energy(d) - q_energy(m)| + tempo + style + (1 - beat_fit(d))
    length  = |r L_d - n_m| / n_m, L_d = d's beats, n_m = m's beats, r = max(1, round(n_m / L_d))
              (a dance shorter than its music phrase repeats, dance/motion.h)
    tempo   = 0.5 |T_d - T_m| / T_m, T = beats per minute (d's recorded tempo, m's local tempo)
    style   = 0.5 when d's style is not the one the music asks for: "modern" above 150 BPM with
              busy onsets (q_onset > 0.75), "indian" below 95 BPM, "salsa" otherwise
    q_energy(m) = quantile, among the reference music phrases, of
                  z(mean dB of m's mel frames) + z(mean onset strength of m)
    q_energy(d) = quantile, among the library's phrases, of d's mean joint speed (body heights/s)
    beat_fit(d) = share of d's kinematic beats (SPEC 7's detector, tools/dance/build_library.py's
                  numpy twin of dance/beat_detect.cpp, on d's frontal 2D projection) within 0.1 s
                  of d's marked beat_times: a choreographer does not pick a dance phrase whose
                  steps do not land on its own beats (time-warping puts the marks, not the
                  steps, on the music's beats). Some demo clips score 0.25-0.5 (docs/decisions/008-demo-model-training.md).

and the label is the cheapest dance phrase (ties: the lower index). The reference music phrases
are the training songs' m2d-analyze phrases, so the rule gives a held-out phrase the same label
whichever set it is in.

    rule_labels.py sets --analysis DIR --library DIR --model PRE.m2dw --infer BIN/m2d-infer --out DIR
        writes labelled.jsonl (demo_data.LABELLED), unlabelled.jsonl (UNLABELLED, no labels) and
        heldout.jsonl + heldout.npy (HELD_OUT, labelled, with the encoder inputs) in DIR
    rule_labels.py agree --model M.m2dw --infer BIN/m2d-infer --sets DIR [--json OUT]
        the predictor's agreement with the rule on the held-out phrases, with two chance levels
    rule_labels.py eval --analysis DIR --library DIR --choreographies DIR --eval BIN/m2d-eval --out DIR
        the rule itself as a choreographer: m2d-infer's choreographies of the held-out songs
        (DIR/<song>.json) with every phrase's dance replaced by the rule's label, scored by
        m2d-eval (beat coverage / hit rate / align score, and its random baseline)
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "dance"))
import demo_data  # noqa: E402
from build_library import detect_beats  # noqa: E402
from library_positions import library_clips  # noqa: E402

BEAT_TOLERANCE = 0.1  # s, m2d-eval's hit window

PHRASINGS = 6  # random phrasings per song on top of m2d-analyze's own


class Choreographer:
    def __init__(self, library_dir: str, reference: list):
        self.lib, clips = library_clips(library_dir)  # version 1 or 2, coco13 positions
        speed, fit = [], []
        for p, clip in zip(self.lib, clips):  # clip: [frames, 13, 3]
            v = np.linalg.norm(np.diff(clip, axis=0), axis=2).sum(axis=1) * float(p["frame_rate"])
            speed.append(float(v.mean()))
            fit.append(beat_fit(clip, float(p["frame_rate"]), np.asarray(p["beat_times"], float)))
        self.beat_fit = np.array(fit)
        self.speed = np.array(speed)
        self.q_dance = rank_quantile(self.speed, self.speed)
        self.beats = np.array([int(p["beats"]) for p in self.lib], float)
        self.tempo = np.array([float(p["tempo"]) for p in self.lib])
        self.style = [p["style"] for p in self.lib]
        feats = np.array([[f["loudness"], f["onset"]] for f in reference])
        self.mu, self.sd = feats.mean(axis=0), feats.std(axis=0) + 1e-9
        self.ref_energy = np.array([self._energy_raw(f) for f in reference])
        self.ref_onset = np.array([f["onset"] for f in reference])

    def _energy_raw(self, f: dict) -> float:
        return float((f["loudness"] - self.mu[0]) / self.sd[0] + (f["onset"] - self.mu[1]) / self.sd[1])

    def wanted_style(self, f: dict) -> str:
        q_onset = rank_quantile(self.ref_onset, np.array([f["onset"]]))[0]
        if f["bpm"] > 150 and q_onset > 0.75:
            return "modern"
        if f["bpm"] < 95:
            return "indian"
        return "salsa"

    def label(self, f: dict) -> int:
        n = float(f["beats"])
        r = np.maximum(1, np.round(n / self.beats))
        length = np.abs(r * self.beats - n) / n
        q_m = rank_quantile(self.ref_energy, np.array([self._energy_raw(f)]))[0]
        energy = 2 * np.abs(self.q_dance - q_m)
        tempo = 0.5 * np.abs(self.tempo - f["bpm"]) / f["bpm"]
        want = self.wanted_style(f)
        style = np.array([0.0 if s == want else 0.5 for s in self.style])
        return int(np.argmin(length + energy + tempo + style + (1 - self.beat_fit)))


def beat_fit(clip: np.ndarray, fps: float, marks: np.ndarray) -> float:
    """Share of the clip's detected dance beats within BEAT_TOLERANCE of its marked beats."""
    d = detect_beats(clip[:, :, :2], fps)
    if len(d) == 0 or len(marks) == 0:
        return 0.0
    return float((np.abs(d[:, None] - marks[None, :]).min(axis=1) <= BEAT_TOLERANCE).mean())


def rank_quantile(ref: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Share of ref strictly below x, plus half the ties: in [0, 1]."""
    ref = np.sort(ref)
    lo = np.searchsorted(ref, x, side="left")
    hi = np.searchsorted(ref, x, side="right")
    return (lo + hi) / (2.0 * len(ref))


def features(song: demo_data.Song, start: float, end: float, n_beats: int) -> dict:
    first, last = song.frame_range(start, end)
    return {"beats": n_beats, "loudness": float(song.mel_db[first:last].mean()),
            "onset": float(song.onset[first:min(last, len(song.onset))].mean()) if last > first else 0.0,
            "bpm": 60.0 * n_beats / max(end - start, 1e-3)}


def song_spans(song: demo_data.Song, seed: int):
    """(sequence name, spans): m2d-analyze's phrasing first, then PHRASINGS random ones."""
    out = [(song.name, [(p["start"], p["end"], len(p["beats"])) for p in song.phrases])]
    rng = np.random.default_rng([seed, sum(map(ord, song.name))])
    for r in range(PHRASINGS):
        out.append((f"{song.name}#r{r}", [(s, e, j - i) for s, e, i, j in demo_data.random_phrasing(song, rng)]))
    return out


def embed(infer: str, model: str, x: np.ndarray, threads: int = 1) -> tuple:
    with tempfile.TemporaryDirectory() as tmp:
        np.save(os.path.join(tmp, "x.npy"), x.astype(np.float32))
        subprocess.run([infer, "--model", model, "--input-tensor", os.path.join(tmp, "x.npy"), "--output-dir", tmp,
                        "--threads", str(threads)], check=True)
        return np.load(os.path.join(tmp, "u.npy")), np.load(os.path.join(tmp, "logits.npy"))


def write_jsonl(path: str, rows: list) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        for r in rows:
            f.write(json.dumps(r) + "\n")
    os.replace(tmp, path)


def cmd_sets(a) -> None:
    songs = {n: demo_data.load_song(a.analysis, n) for n in demo_data.TRAIN + demo_data.HELD_OUT}
    reference = [features(songs[n], p["start"], p["end"], len(p["beats"])) for n in demo_data.TRAIN
                 for p in songs[n].phrases]
    ch = Choreographer(a.library, reference)
    os.makedirs(a.out, exist_ok=True)
    summary = {}
    for set_name, names, labelled in (("labelled", demo_data.LABELLED, True),
                                      ("unlabelled", demo_data.UNLABELLED, False),
                                      ("heldout", demo_data.HELD_OUT, True)):
        rows, xs = [], []
        for n in names:
            for seq, spans in song_spans(songs[n], a.seed):
                for idx, (s, e, nb) in enumerate(spans):
                    xs.append(demo_data.window_tensor(songs[n], s, e))
                    row = {"song": seq, "index": idx, "start": round(s, 4), "end": round(e, 4)}
                    if labelled:
                        k = ch.label(features(songs[n], s, e, nb))
                        row["dance_id"], row["style"] = ch.lib[k]["id"], ch.lib[k]["style"]
                    rows.append(row)
        x = np.stack(xs)[:, None]
        u, _ = embed(a.infer, a.model, x, a.threads)
        for r, v in zip(rows, u):
            r["u"] = [float(f"{z:.7g}") for z in v]
        write_jsonl(os.path.join(a.out, f"{set_name}.jsonl"), rows)
        if set_name == "heldout":
            np.save(os.path.join(a.out, "heldout.npy"), x.astype(np.float32))
        ids = [r.get("dance_id") for r in rows if "dance_id" in r]
        summary[set_name] = {"phrases": len(rows), "songs": len(names), "distinct_labels": len(set(ids))}
        print(f"rule_labels.py: {set_name}: {summary[set_name]}", flush=True)
    with open(os.path.join(a.out, "sets.json"), "w") as f:
        json.dump(summary, f, indent=1)


def cmd_agree(a) -> None:
    rows = [json.loads(line) for line in open(os.path.join(a.sets, "heldout.jsonl"))]
    train = [json.loads(line)["dance_id"] for line in open(os.path.join(a.sets, "labelled.jsonl"))]
    x = np.load(os.path.join(a.sets, "heldout.npy"))
    _, logits = embed(a.infer, a.model, x, a.threads)
    with open(os.path.join(a.library, "library.json")) as f:
        ids = [p["id"] for p in json.load(f)["phrases"]]
    truth = np.array([ids.index(r["dance_id"]) for r in rows])
    order = np.argsort(-logits, axis=1)
    own = np.array([not r["song"].count("#") for r in rows])  # m2d-analyze's own phrases
    majority = max(set(train), key=train.count)
    res = {
        "model": a.model, "phrases": int(len(rows)), "analyze_phrases": int(own.sum()),
        "top1": float((order[:, 0] == truth).mean()), "top5": float((order[:, :5] == truth[:, None]).any(1).mean()),
        "top1_analyze_phrases": float((order[own, 0] == truth[own]).mean()),
        "chance_uniform_top1": 1.0 / logits.shape[1], "chance_uniform_top5": 5.0 / logits.shape[1],
        "chance_majority_top1": float((truth == ids.index(majority)).mean()),
        "distinct_predicted": int(len(set(order[:, 0].tolist()))),
    }
    print(json.dumps(res, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)


def cmd_eval(a) -> None:
    songs = {n: demo_data.load_song(a.analysis, n) for n in demo_data.TRAIN + demo_data.HELD_OUT}
    reference = [features(songs[n], p["start"], p["end"], len(p["beats"])) for n in demo_data.TRAIN
                 for p in songs[n].phrases]
    ch = Choreographer(a.library, reference)
    os.makedirs(a.out, exist_ok=True)
    keys = ("beat_coverage", "beat_hit_rate", "beat_align_score")
    mean = {w: dict.fromkeys(keys, 0.0) for w in ("rule", "random")}
    print("| song | rule cov / hit / BA | random cov / hit / BA |\n|---|---|---|")
    for n in demo_data.HELD_OUT:
        with open(os.path.join(a.choreographies, n + ".json")) as f:
            c = json.load(f)
        for p in c["phrases"]:
            k = ch.label(features(songs[n], p["start"], p["end"], len(p["beats"])))
            p["dance_index"], p["dance_id"], p["dance_beats"] = k, ch.lib[k]["id"], int(ch.lib[k]["beats"])
            p["dance_name"] = ch.lib[k]["name"]
        path = os.path.join(a.out, n + ".json")
        write_jsonl(path, [c])
        e = json.loads(subprocess.run([a.eval, "--choreography", path, "--random-trials", str(a.random_trials)],
                                      capture_output=True, text=True, check=True).stdout)
        res = {"rule": e, "random": e["baselines"]["random"]}
        print(f"| {n} | " + " | ".join(" / ".join(f"{res[w][m]:.3f}" for m in keys) for w in ("rule", "random")) + " |")
        for w in res:
            for m in keys:
                mean[w][m] += res[w][m] / len(demo_data.HELD_OUT)
    print(f"| **mean of {len(demo_data.HELD_OUT)}** | " +
          " | ".join(" / ".join(f"{mean[w][m]:.3f}" for m in keys) for w in ("rule", "random")) + " |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("sets")
    s.add_argument("--analysis", required=True)
    s.add_argument("--library", required=True)
    s.add_argument("--model", required=True, help="the pre-trained .m2dw whose E gives u")
    s.add_argument("--infer", required=True, help="m2d-infer executable")
    s.add_argument("--out", required=True)
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--threads", type=int, default=1, help="m2d-infer threads")
    g = sub.add_parser("agree")
    g.add_argument("--model", required=True)
    g.add_argument("--infer", required=True)
    g.add_argument("--sets", required=True)
    g.add_argument("--library", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..",
                                                      "models", "demo_library"))
    g.add_argument("--json")
    g.add_argument("--threads", type=int, default=1, help="m2d-infer threads")
    e = sub.add_parser("eval")
    e.add_argument("--analysis", required=True)
    e.add_argument("--library", required=True)
    e.add_argument("--choreographies", required=True, help="folder of m2d-infer's <song>.json of the held-out songs")
    e.add_argument("--eval", required=True, help="m2d-eval executable")
    e.add_argument("--out", required=True)
    e.add_argument("--random-trials", type=int, default=50)
    a = ap.parse_args()
    {"sets": cmd_sets, "agree": cmd_agree, "eval": cmd_eval}[a.cmd](a)


if __name__ == "__main__":
    main()
