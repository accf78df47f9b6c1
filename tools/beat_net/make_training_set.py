#!/usr/bin/env python3
"""Builds the beat network's training set (docs/beats.md, "The beat activation network")
reproducibly into a folder: 30-second FLAC renders with a <name>.gt.json each, as
tools/corpus/build_devset.py writes them, but from other material than the development set, so
that the development set stays a test the network never saw:
  * generated songs (CC0): the development set's generator with other seeds and random settings
    (meter, tempo 60-200 BPM, swing, tempo ramps, pickups, mid-bar starts, sparse songs);
  * syncopated grooves (CC0): the same generator playing drum, bass, comping and lead patterns
    drawn from GROOVES_4 / GROOVES_3 below;
  * MMA arrangements (Debian mma, GPL-2.0-or-later, Bob van der Poel) from every 4/4 and 3/4
    groove of its standard library except the development set's, at random tempi;
  * game music (--game-midi N: up to N excerpts per file): the MIDI files of Debian's
    simutrans-data (Artistic-1.0, the Simutrans team) and freedink-data (zlib and the licences
    its copyright file lists per file), 30-second excerpts spread over each file, the grid moved
    onto the notes' lead-in as the development set's Planet Blupi songs. Neither package is the
    development set's or the blind evaluation's. Every third file's excerpts go to
    OUT_DIR/heldout/ (not trained on: bench/beat_metrics.py OUT_DIR/heldout measures beats on game
    music the network never saw; their bar lines are not reliable, see docs/beats.md);
  * synthetic songs (--synthetic N, CC0, 22050 Hz): click-and-chord songs in 2/4, 3/4, 4/4 and 6/8
    with random pickups, tempi and lengths (12-30 s), and a drum-kit song (kick, snare, hi-hat
    eighths, a chord per bar) at random tempi: the plainest material there is, which the network
    must count right as well (tests/audio/test_musical_time.cpp and test_beat_net.py build songs
    of the same kind with their own seeds).
Usage: /usr/bin/python3 tools/beat_net/make_training_set.py OUT_DIR [--generated N] [--mma N] [--grooves N] [--game-midi N]
       [--synthetic N] [--batch K]
(batch K > 0 adds other songs beside batch 0's: other seeds, tempi and charts)"""
import glob
import json
import os
import random
import re
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "corpus"))
import build_devset as dev  # noqa: E402
import numpy as np  # noqa: E402
import soundfile as sf  # noqa: E402
from synthetic_songs import SYNTH_SR, click_song, drum_song  # noqa: E402

MMA_LIB = "/usr/share/mma/lib/stdlib"
GAME_MIDI = [("/usr/share/games/simutrans/music/*.mid", "Debian simutrans-data", "Artistic-1.0 (Simutrans team)"),
             ("/usr/share/games/dink/dink/Sound/*.mid", "Debian freedink-data",
              "zlib or as /usr/share/doc/freedink-data/copyright lists (Seth A. Robinson and others)")]


def generated_spec(i, rng):
    meter = rng.choice([(4, 4)] * 4 + [(3, 4)] * 2 + [(2, 4), (6, 8), (6, 8)])
    bpm = rng.uniform(60, 200)
    if meter == (6, 8):
        bpm = rng.uniform(45, 110)
    per_bar = meter[0] // 3 if meter[1] == 8 else meter[0]
    s = {"name": "train_gen_%03d" % i, "meter": meter, "bpm": round(bpm, 1), "seed": 5000 + i,
         "bars": int(bpm / 60 * 40 / per_bar) + 4, "program": rng.choice([0, 4, 24, 16, 5, 26, 48, 80])}
    if meter[1] == 4 and rng.random() < 0.25:
        s["swing"] = round(rng.uniform(0.08, 0.18), 3)
    r = rng.random()
    if r < 0.15:
        s["bpm_end"] = round(s["bpm"] * rng.uniform(1.05, 1.12), 1)
    elif r < 0.3:
        s["bpm_end"] = round(s["bpm"] * rng.uniform(0.88, 0.95), 1)
    if rng.random() < 0.3:
        s["pickup"] = rng.randrange(1, per_bar) if per_bar > 1 else 1
    s["drums"] = rng.random() > 0.15
    s["walking"] = rng.random() < 0.4
    s["offbeat_chords"] = rng.random() < 0.35
    s["kick3"] = rng.random() < 0.8
    s["ride"] = rng.random() < 0.2
    s["melody"] = rng.random() < 0.9
    s["chord_bars"] = rng.choice([1, 1, 2])
    s["start"] = 0.0 if rng.random() < 0.5 else round(60.0 / s["bpm"] * rng.uniform(2, 9), 3)
    return s


# Grooves of the syncopated training songs, positions in beats within a bar: what real
# arrangements do and the plain generator does not (kicks on the "and", tresillo 3-3-2, off-beat
# bass, skanks, hi-hats on the off-beat only, half-time snares, sixteenths, off-beat leads).
GROOVES_4 = {
    "kick": [[0, 2], [0, 1.5, 2], [0, 1.5, 2, 3.5], [0, 0.75, 1.5, 2, 2.75, 3.5], [0, 2.5], [0, 0.5, 2, 2.5],
             [0, 1, 2, 3], [0, 1.75, 2.5], [0, 1.5, 3], [0.5, 1.5, 2.5, 3.5], [0, 2.75], []],
    "snare": [[1, 3], [1, 3, 3.75], [1, 2.75, 3], [2], [1, 3, 3.5], [1, 1.75, 3], [], [1, 3]],
    "hat": [[k / 2 for k in range(8)], [k / 4 for k in range(16)], [0.5, 1.5, 2.5, 3.5], [], [k / 2 for k in range(8)],
            [0, 0.75, 1, 1.75, 2, 2.75, 3, 3.75], [k / 2 for k in range(1, 8, 2)] + [0, 2]],
    "bass": [[0, 2], [0, 1.5, 2, 3.5], [0.5, 1.5, 2.5, 3.5], [k / 2 for k in range(8)], [0, 0.75, 1.5, 2, 2.75, 3.5],
             [0, 1, 2, 3], [0, 2.5, 3]],
    "comp": [[0.5, 1.5, 2.5, 3.5], [0, 1.5, 3], [1, 3], [0, 0.75, 1.5, 2.5, 3.25], [], [k / 2 for k in range(8)],
             [0.5, 1, 2.5, 3]],
    "lead": [[], [0.5, 1.5, 2.5, 3.25], [0, 0.75, 1.5, 2, 3], [k / 4 for k in range(1, 16, 2)], [0, 1, 1.5, 2.5, 3]],
}
GROOVES_3 = {
    "kick": [[0], [0, 1.5], [0, 2], [0, 2.5], [0, 1, 2]],
    "snare": [[1, 2], [2], [1.5], [], [1]],
    "hat": [[k / 2 for k in range(6)], [0.5, 1.5, 2.5], [1, 2], [k / 4 for k in range(12)]],
    "bass": [[0], [0, 1, 2], [0, 1.5, 2.5], [0, 2]],
    "comp": [[1, 2], [0.5, 1.5, 2.5], [0, 1.5], [1.5, 2.5], []],
    "lead": [[], [0.5, 1.5, 2.5], [0, 1, 1.5, 2], [k / 2 for k in range(6)]],
}


def groove_spec(i, rng):
    per_bar = rng.choice([4, 4, 4, 3])
    pools = GROOVES_4 if per_bar == 4 else GROOVES_3
    pat = {part: rng.choice(pool) for part, pool in pools.items()}
    if not pat["kick"] and not pat["snare"]:
        pat["kick"] = pools["kick"][0]
    pat["pad"] = rng.random() < 0.5
    pat["hat_note"] = rng.choice([42, 42, 44, 46, 51, 54, 69, 70])
    bpm = rng.uniform(70, 200)
    s = {"name": "train_groove_%03d" % i, "meter": (per_bar, 4), "bpm": round(bpm, 1), "seed": 9000 + i,
         "bars": int(bpm / 60 * 40 / per_bar) + 4, "program": rng.choice([0, 4, 24, 16, 5, 26, 48, 80, 81, 30]),
         "pattern": pat, "chord_bars": rng.choice([1, 1, 2])}
    if rng.random() < 0.25:
        s["pickup"] = rng.randrange(1, per_bar)
    s["start"] = 0.0 if rng.random() < 0.5 else round(60.0 / s["bpm"] * rng.uniform(2, 9), 3)
    return s


def mma_grooves():
    """(groove, beats per bar) for the base groove of every 4/4 or 3/4 groove file but the dev set's."""
    used = {g.lower() for _, g, *_ in dev.MMA_SONGS}
    out = []
    for path in sorted(glob.glob(os.path.join(MMA_LIB, "*.mma"))):
        text = open(path, errors="replace").read()
        m = re.search(r"^\s*Time\s+(\d+)", text, re.M)
        if not m or m.group(1) not in ("3", "4"):
            continue
        names = re.findall(r"^\s*DefGroove\s+(\S+)", text, re.M)
        base = [n for n in names if not re.search(r"(Intro|End|Fill|Sus|Plus|Break)", n)]
        for n in base[:2]:
            if n.lower() not in used:
                out.append((n, int(m.group(1))))
    return out


def game_midi_files():
    """(path, source, licence, MidiFile) of every readable game MIDI file in 2, 3 or 4 beats per bar
    (6/8 and 12/8 count dotted quarters); files mido cannot read or in other meters are skipped, said."""
    out = []
    for pattern, source, licence in GAME_MIDI:
        for path in sorted(glob.glob(pattern)):
            try:
                mid = dev.mido.MidiFile(path)
            except Exception as e:  # mido raises its own types for a malformed meta event
                print("skipped %s: %s" % (path, e), file=sys.stderr)
                continue
            sigs = [(m.numerator, m.denominator) for _, m in dev.timed(mid) if m.type == "time_signature"]
            if any(n not in (1, 2, 3, 4, 6, 12) or (d == 16) for n, d in sigs):
                print("skipped %s: meter %s" % (path, sigs), file=sys.stderr)
                continue
            if mid.length < dev.SECONDS + 5:
                continue
            out.append((path, source, licence, mid))
    return out


def write_synthetic(out, n):
    """n synthetic songs: the first 64 of every 90 click-and-chord songs cycling through 2/4, 3/4,
    4/4 and 6/8, the other 26 drum-kit songs; deterministic."""
    rng = np.random.default_rng(4242)
    for i in range(n):
        if i % 90 < 64:
            meter, sub = [(2, 1), (3, 1), (4, 1), (2, 3)][i % 4]
            period = rng.uniform(0.45, 1.0) if sub == 3 else rng.uniform(0.3, 1.0)
            y, beats, pos, meter = click_song(rng, meter, int(rng.integers(0, meter)), period, rng.uniform(12, 30), sub)
            name = "train_click_%03d" % i
        else:
            y, beats, pos, meter = drum_song(rng, rng.uniform(70, 180), rng.uniform(12, 30))
            name = "train_drums_%03d" % i
        sf.write(os.path.join(out, name + ".flac"), (y / np.abs(y).max() * 0.8).astype(np.float32), SYNTH_SR, subtype="PCM_16")
        gt = {"source": "synthetic", "beats": [round(b, 6) for b in beats], "beat_positions": pos,
              "downbeats": [round(b, 6) for b, p in zip(beats, pos) if p == 1], "meter": meter, "licence": "CC0-1.0"}
        with open(os.path.join(out, name + ".gt.json"), "w") as f:
            json.dump(gt, f)
        print(name, "synthetic", flush=True)


def main():
    args = sys.argv[1:]
    n_gen = int(args[args.index("--generated") + 1]) if "--generated" in args else 80
    n_mma = int(args[args.index("--mma") + 1]) if "--mma" in args else 160
    n_groove = int(args[args.index("--grooves") + 1]) if "--grooves" in args else 0
    n_game = int(args[args.index("--game-midi") + 1]) if "--game-midi" in args else 0
    n_synth = int(args[args.index("--synthetic") + 1]) if "--synthetic" in args else 0
    batch = int(args[args.index("--batch") + 1]) if "--batch" in args else 0
    out = [a for i, a in enumerate(args) if not a.startswith("--") and (i == 0 or not args[i - 1].startswith("--"))][0]
    os.makedirs(out, exist_ok=True)
    if n_game:
        os.makedirs(os.path.join(out, "heldout"), exist_ok=True)
    if n_synth:
        write_synthetic(out, n_synth)
    rng = random.Random(20261225 + batch)
    tag = "" if batch == 0 else "b%d_" % batch
    grooves = mma_grooves()
    rng.shuffle(grooves)
    with tempfile.TemporaryDirectory() as tmp:
        jobs = []
        for i in range(n_gen):
            s = generated_spec(i + 1000 * batch, rng)
            s["name"] = "train_gen_%s%03d" % (tag, i)
            jobs.append((s["name"], lambda s=s: dev.generate(s), s["start"], "generated", "CC0-1.0", False))
        for i in range(n_groove):
            s = groove_spec(i + 1000 * batch, rng)
            s["name"] = "train_groove_%s%03d" % (tag, i)
            jobs.append((s["name"], lambda s=s: dev.generate(s), s["start"], "generated groove", "CC0-1.0", False))
        for i in range(n_mma):
            groove, per_bar = grooves[i % len(grooves)]
            tempo = rng.randrange(70, 181 + 20 * min(batch, 1)) if per_bar == 4 else rng.randrange(90, 191)
            chart = rng.choice(sorted(dev.CHARTS))
            beat_s = 60.0 / tempo
            start = rng.choice([0.0, rng.uniform(1, 8) * beat_s])
            bars = int((dev.SECONDS + start) / (beat_s * per_bar)) + 3
            name = "train_mma_%s%03d" % (tag, i)

            def load(groove=groove, tempo=tempo, chart=chart, bars=bars, name=name, per_bar=per_bar):
                return dev.mma_grid(dev.mma_song(groove, tempo, chart, bars, tmp, name), per_bar, 1)
            jobs.append((name, load, round(start, 3), "mma groove %s at %d" % (groove, tempo), "GPL-2.0-or-later", False))
        for k, (path, source, licence, mid) in enumerate(game_midi_files() if n_game else []):
            # Excerpts spread over the file (the intro, the middle, the end differ), each moved by a
            # random few seconds; at most n_game, fewer for short files.
            span = mid.length - dev.SECONDS - 2
            n = max(1, min(n_game, int(span // 25) + 1))
            for j in range(n):
                start = max(0.0, min(span, span * (j + 0.5) / n + rng.uniform(-3, 3)))
                # Every third file is held out (OUT_DIR/heldout/): game music the network never
                # saw, to measure beats on (bench/beat_metrics.py OUT_DIR/heldout).
                name = ("heldout/heldout_game_%s%03d_%d" if k % 3 == 0 else "train_game_%s%03d_%d") % (tag, k, j)
                jobs.append((name, lambda p=path: dev.mido.MidiFile(p), round(start, 3), source + ": " + path, licence, True))
        for name, load, start, source, licence, align in jobs:
            if os.path.exists(os.path.join(out, name + ".gt.json")):
                continue
            try:
                y, gt = dev.make_entry(name, load(), start, source, licence, source, tmp, align)
            except Exception as e:  # a groove MMA cannot arrange is skipped, said
                print("skipped %s: %s" % (name, e), file=sys.stderr)
                continue
            if len(gt["beats"]) < 16:
                continue
            sf.write(os.path.join(out, name + ".flac"), y, dev.SR, subtype="PCM_16")
            with open(os.path.join(out, name + ".gt.json"), "w") as f:
                json.dump(gt, f)
            print(name, source, flush=True)


if __name__ == "__main__":
    main()
