#!/usr/bin/env python3
"""Builds the beats-and-bars development set (docs/beats.md) reproducibly into a folder
(default: devset/ at the repository root, git-ignored): 30-second FLAC renders at 44.1 kHz with a
<name>.gt.json each (beats, downbeats, beat positions, meter) taken from the MIDI tempo map and
time-signature events, and manifest.json saying where every song comes from and its licence.

Sources (all Debian packages or generated here; none of the blind-evaluation packages):
  * generated songs (this script, CC0): drums / bass / chords / melody in 2/4, 3/4, 4/4, 6/8,
    60-200 BPM, swing, tempo curves, pickup bars, excerpts that start mid-bar, sparse songs;
  * planetblupi-music-midi (GPL-3+, Daniel Roux, EPSITEC SA & Denis Dumoulin): 30 s excerpts;
  * abcmidi's examples (GPL-2+, James Allwright et al.), through abc2midi;
  * arrangements by mma (GPL-2+, Bob van der Poel) from its groove library over chord charts
    written here: bossa nova, samba, ska, salsa, funk, swing, boogie, tango, four waltzes, 6/8.
Rendering: fluidsynth with fluid-soundfont-gm's FluidR3_GM.sf2 (MIT). Needs the Debian packages
fluidsynth, fluid-soundfont-gm, python3-mido, python3-soundfile, abcmidi, planetblupi-music-midi,
mma.

A beat is one 1/d note of an n/d signature, a dotted quarter in compound 6/8, 9/8, 12/8 (so 6/8
has 2 beats per bar); bars start at each time-signature event. Planet Blupi's music004-009 play every note a constant
lead-in (~20 of 192 ticks) after their grid: for those files the grid is moved onto the notes
(note_offset_ticks in the .gt.json); generated songs are exact by construction.
Usage: /usr/bin/python3 tools/corpus/build_devset.py [OUT_DIR] [--only NAME]"""
import json
import os
import random
import subprocess
import sys
import tempfile

import mido
import numpy as np
import soundfile as sf

SF2 = "/usr/share/sounds/sf2/FluidR3_GM.sf2"
SR = 44100
SECONDS = 30.0
TPB = 480


def timed(mid):
    """Every message of every track with its absolute tick."""
    for track in mid.tracks:
        t = 0
        for msg in track:
            t += msg.time
            yield t, msg


def beat_grid(mid, t_end_ticks):
    """(beat ticks, positions, beats per bar per beat) from the time signatures of a MidiFile."""
    ts = [(t, msg.numerator, msg.denominator) for t, msg in timed(mid) if msg.type == "time_signature"]
    if not ts or ts[0][0] > 0:
        ts.insert(0, (0, 4, 4))
    ts.sort()
    dedup = []
    for e in ts:
        if dedup and dedup[-1][0] == e[0]:
            dedup[-1] = e
        else:
            dedup.append(e)
    ticks, pos, meters = [], [], []
    tpb = mid.ticks_per_beat
    for i, (t0, num, den) in enumerate(dedup):
        t1 = dedup[i + 1][0] if i + 1 < len(dedup) else t_end_ticks
        compound = den == 8 and num in (6, 9, 12)
        beat = tpb * 4 // den * (3 if compound else 1)
        per_bar = num // 3 if compound else num
        t, k = t0, 0
        while t < t1:
            ticks.append(t)
            pos.append(k % per_bar + 1)
            meters.append(per_bar)
            t += beat
            k += 1
    return ticks, pos, meters


def note_offset(mid):
    """Ticks by which the notes sit after the beat grid: the most common note-on residual on the
    sixteenth grid (+-3 ticks) when at least half of the notes share it (some files play every note
    a constant lead-in after the bar line; swung eighths leave the on-beat notes at 0); else 0.
    The sixteenth grid, not the eighth: a part written on the "e" and the "a" of the beat sits a
    sixteenth off the eighth grid, and there splits the residuals in two (music008: 52 % at -28
    ticks on the eighth grid, 100 % at +20 on the sixteenth, as its sibling files)."""
    g = mid.ticks_per_beat // 4
    r = np.asarray([t % g if t % g < g / 2 else t % g - g for t, msg in timed(mid) if msg.type == "note_on" and msg.velocity > 0])
    if not len(r):
        return 0
    counts = {int(v): int(np.sum(np.abs(r - v) <= 3)) for v in np.unique(r)}
    best = max(sorted(counts), key=lambda v: counts[v])
    return int(np.median(r[np.abs(r - best) <= 3])) if counts[best] >= 0.5 * len(r) else 0


def tick_to_seconds(mid):
    tempos = sorted((t, msg.tempo) for t, msg in timed(mid) if msg.type == "set_tempo")
    if not tempos or tempos[0][0] > 0:
        tempos.insert(0, (0, 500000))
    tpb = mid.ticks_per_beat

    def conv(tick):
        s, last_t, last_tempo = 0.0, 0, tempos[0][1]
        for t, tempo in tempos:
            if t >= tick:
                break
            s += (t - last_t) * last_tempo / 1e6 / tpb
            last_t, last_tempo = t, tempo
        return s + (tick - last_t) * last_tempo / 1e6 / tpb
    return conv


def last_tick(mid):
    return max((t for t, _ in timed(mid)), default=0)


def render(mid_path, wav_path):
    subprocess.run(["fluidsynth", "-n", "-i", "-q", "-F", wav_path, "-T", "wav", "-O", "float", "-r", str(SR), SF2,
                    mid_path], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def truncate(mid, seconds):
    """A copy of mid cut after `seconds` (+2 s of margin), every note released at the cut."""
    conv = tick_to_seconds(mid)
    out = mido.MidiFile(ticks_per_beat=mid.ticks_per_beat, type=mid.type)
    for track in mid.tracks:
        nt, t, last = mido.MidiTrack(), 0, 0
        for msg in track:
            t += msg.time
            if msg.type == "end_of_track":
                continue
            if conv(t) > seconds + 2.0:
                break
            nt.append(msg.copy(time=t - last))
            last = t
        for ch in range(16):
            nt.append(mido.Message("control_change", channel=ch, control=123, value=0, time=0))
        nt.append(mido.MetaMessage("end_of_track", time=0))
        out.tracks.append(nt)
    return out


def make_entry(name, mid, start, source, licence, notes, tmp, align_notes=False):
    """Renders mid, cuts [start, start + 30) s, writes <name>.flac and <name>.gt.json."""
    mid = truncate(mid, start + SECONDS)
    base = os.path.basename(name)  # a name may carry a subfolder of the output (a held-out song)
    mp, wp = os.path.join(tmp, base + ".mid"), os.path.join(tmp, base + ".wav")
    mid.save(mp)
    render(mp, wp)
    y, sr = sf.read(wp, dtype="float64", always_2d=True)
    a, b = int(round(start * sr)), int(round((start + SECONDS) * sr))
    y = y[a:b]
    if len(y) < b - a:
        y = np.concatenate([y, np.zeros((b - a - len(y), y.shape[1]))])
    peak = np.max(np.abs(y))
    if peak > 0:
        y = y / peak * 10 ** (-1 / 20)
    conv = tick_to_seconds(mid)
    ticks, pos, meters = beat_grid(mid, last_tick(mid) + 8 * mid.ticks_per_beat)
    lead = note_offset(mid) if align_notes else 0
    beats, bpos, bmeter = [], [], []
    for tk, p, m in zip(ticks, pos, meters):
        s = conv(tk + lead) - start
        if -1e-6 <= s < SECONDS - 1e-6:
            beats.append(round(max(s, 0.0), 6))
            bpos.append(p)
            bmeter.append(m)
    meter = max(set(bmeter), key=bmeter.count) if bmeter else 4
    gt = {"source": "midi", "beats": beats, "beat_positions": bpos,
          "downbeats": [t for t, p in zip(beats, bpos) if p == 1], "meter": meter, "excerpt_start_s": start,
          "origin": source, "licence": licence, "notes": notes, "note_offset_ticks": lead,
          "beat_definition": "one beat per 1/d note of the n/d signature (dotted quarter in 6/8, 9/8, 12/8); bars from each time-signature event"}
    return y, gt


# ---- generated songs ---------------------------------------------------------------------------

GM_KICK, GM_SNARE, GM_HAT, GM_RIDE, GM_SIDE = 36, 38, 42, 51, 37
PROGRESSIONS = [[0, 5, 3, 4], [0, 3, 4, 4], [0, 5, 1, 4], [0, 4, 5, 3]]
MAJOR = [0, 2, 4, 5, 7, 9, 11]


def generate(spec):
    """A MidiFile from a spec dict: meter (num, den), bpm, bpm_end (tempo ramp), swing (0..0.33 of
    an eighth pair), pickup (beats), drums, bars, seed, program."""
    rng = random.Random(spec["seed"])
    num, den = spec["meter"]
    compound = den == 8 and num in (6, 9, 12)
    sub = 3 if compound else 2                    # subdivisions per beat
    per_bar = num // 3 if compound else num
    beat_ticks = TPB * 4 // den * (3 if compound else 1)
    sub_ticks = beat_ticks // sub
    bars, pickup = spec["bars"], spec.get("pickup", 0)
    mid = mido.MidiFile(ticks_per_beat=TPB)
    meta = mido.MidiTrack()
    mid.tracks.append(meta)
    events = []                                   # (tick, msg)
    if pickup:
        pden = den if not compound else 8
        pnum = pickup * (3 if compound else 1)
        events.append((0, mido.MetaMessage("time_signature", numerator=pnum, denominator=pden)))
    bar0 = pickup * beat_ticks
    events.append((bar0, mido.MetaMessage("time_signature", numerator=num, denominator=den)))
    total_beats = pickup + bars * per_bar
    b0, b1 = spec["bpm"], spec.get("bpm_end", spec["bpm"])
    for k in range(0, total_beats, 1 if b1 != b0 else total_beats):
        bpm = (b0 + (b1 - b0) * k / max(1, total_beats - 1)) * (1.5 if compound else 1.0)  # set_tempo counts quarters
        events.append((k * beat_ticks, mido.MetaMessage("set_tempo", tempo=mido.bpm2tempo(bpm))))
    swing = spec.get("swing", 0.0)

    def at(beat_index, subdiv=0):
        t = beat_index * beat_ticks + subdiv * sub_ticks
        if sub == 2 and subdiv == 1:
            t += int(swing * beat_ticks)
        return t

    def note(ch, t, dur, pitch, vel):
        events.append((t, mido.Message("note_on", channel=ch, note=pitch, velocity=vel)))
        events.append((t + max(1, dur), mido.Message("note_off", channel=ch, note=pitch, velocity=0)))

    root = 48 + rng.randrange(0, 7)
    prog = PROGRESSIONS[spec["seed"] % len(PROGRESSIONS)]
    events.append((0, mido.Message("program_change", channel=0, program=spec.get("program", 0))))
    events.append((0, mido.Message("program_change", channel=1, program=33)))
    events.append((0, mido.Message("program_change", channel=2, program=spec.get("lead", 73))))
    change_every = spec.get("chord_bars", 1)
    for bi in range(-1 if pickup else 0, bars):
        first = pickup + bi * per_bar
        degree = prog[(max(bi, 0) // change_every) % len(prog)]
        chord_root = root + MAJOR[degree]
        triad = [chord_root, chord_root + (3 if degree in (1, 2, 5) else 4), chord_root + 7]
        for j in range(per_bar):
            b = first + j
            if b < 0 or (bi < 0 and b >= pickup):
                continue
            in_bar = bi >= 0
            if in_bar and "pattern" in spec:
                # A groove of the training set (tools/beat_net): per part the positions in the bar
                # (beats, fractions for syncopation); the song's beats stay the MIDI grid's.
                pat = spec["pattern"]

                def hits(part):
                    return [int(round((p - j) * beat_ticks)) for p in pat.get(part, []) if j <= p < j + 1]
                for d in hits("kick"):
                    note(9, at(b) + d, 60, GM_KICK, 110 if d == 0 and j == 0 else 95)
                for d in hits("snare"):
                    note(9, at(b) + d, 60, GM_SNARE, 90)
                for d in hits("hat"):
                    note(9, at(b) + d, 30, pat.get("hat_note", GM_HAT), 60)
                for d in hits("bass"):
                    note(1, at(b) + d, sub_ticks - 20, chord_root - 12 + (7 if d and rng.random() < 0.3 else 0), 95)
                for d in hits("comp"):
                    for p in triad:
                        note(0, at(b) + d, sub_ticks - 20, p + 12, 60)
                if pat.get("pad") and j == 0:
                    for p in triad:
                        note(0, at(b), per_bar * beat_ticks - 20, p, 40)
                for d in hits("lead"):
                    note(2, at(b) + d, sub_ticks - 20, root + 24 + rng.choice(MAJOR), 80)
                continue
            if spec.get("drums", True):
                kick = (j == 0) or (per_bar == 4 and j == 2 and spec.get("kick3", True))
                if in_bar and kick:
                    note(9, at(b), 60, GM_KICK, 110 if j == 0 else 90)
                if in_bar and ((per_bar == 4 and j in (1, 3)) or (per_bar == 2 and j == 1) or (per_bar == 3 and j > 0)):
                    note(9, at(b), 60, GM_SNARE if per_bar != 3 else GM_SIDE, 85)
                for s in range(sub):
                    note(9, at(b, s), 30, GM_HAT if not spec.get("ride") else GM_RIDE, 70 if s == 0 else 50)
            if in_bar:
                # bass: root on the downbeat, fifth / octave on the other beats
                bass = chord_root - 12 if j == 0 else chord_root - 12 + (7 if j % 2 else 12)
                if j == 0 or spec.get("walking", False) or per_bar == 3:
                    note(1, at(b), beat_ticks - 20, bass, 100 if j == 0 else 75)
                # chords: a comp on every beat but the first in 3/4 (waltz), on 1 (and off-beats) else
                if per_bar == 3 and not compound:
                    if j > 0:
                        for p in triad:
                            note(0, at(b), beat_ticks // 2, p + 12, 60)
                    else:
                        for p in triad:
                            note(0, at(b), beat_ticks - 10, p, 45)
                elif j == 0:
                    for p in triad:
                        note(0, at(b), per_bar * beat_ticks - 20, p + 12, 70)
                elif spec.get("offbeat_chords"):
                    for p in triad:
                        note(0, at(b, 1), sub_ticks - 10, p + 12, 55)
            # melody: chord tones on strong beats, scale tones between, some rests
            if spec.get("melody", True):
                for s in range(sub):
                    if rng.random() < (0.55 if s == 0 else 0.3):
                        p = (rng.choice(triad) + 24) if s == 0 else root + 24 + rng.choice(MAJOR)
                        note(2, at(b, s), sub_ticks - 10, p, 80 if s == 0 else 65)
    events.sort(key=lambda e: (e[0], 0 if e[1].is_meta else (1 if e[1].type == "note_off" else 2)))
    tracks = {}
    for t, msg in events:
        key = "meta" if msg.is_meta else msg.channel
        tracks.setdefault(key, []).append((t, msg))
    for key, evs in tracks.items():
        tr = meta if key == "meta" else mido.MidiTrack()
        if key != "meta":
            mid.tracks.append(tr)
        last = 0
        for t, msg in evs:
            tr.append(msg.copy(time=t - last))
            last = t
    return mid


def generated_specs():
    specs = []
    meters = [(4, 4), (4, 4), (3, 4), (6, 8), (2, 4), (4, 4), (3, 4), (4, 4), (6, 8), (4, 4), (2, 4), (3, 4)]
    bpms = [60, 72, 84, 96, 104, 112, 120, 128, 138, 150, 165, 180, 200, 90, 100, 144, 76, 132, 160, 116, 68, 124, 186, 108]
    for i, bpm in enumerate(bpms):
        m = meters[i % len(meters)]
        if m == (6, 8):
            bpm = min(bpm, 140) * 0.66 + 20            # dotted-quarter beats of a playable 6/8
        s = {"name": "gen_%02d" % i, "meter": m, "bpm": round(bpm, 1), "seed": 100 + i, "bars": int(bpm / 60 * 40 / (m[0] // 3 if m[1] == 8 else m[0])) + 4}
        if i % 5 == 1:
            s["swing"] = 0.16 if m[1] == 4 else 0.0     # triplet-ish swing of the eighths
        if i % 6 == 2:
            s["bpm_end"] = round(s["bpm"] * 1.12, 1)    # accelerando
        if i % 6 == 5:
            s["bpm_end"] = round(s["bpm"] * 0.9, 1)     # ritardando
        if i % 4 == 3:
            s["pickup"] = 1 if m[0] != 2 else 1
        if i % 7 == 4:
            s["pickup"] = 2 if (m[0] // (3 if m[1] == 8 else 1)) > 2 else 1
        if i % 8 == 6:
            s["drums"] = False                          # piano, bass and melody only
        if i % 3 == 0:
            s["walking"] = True
        if i % 4 == 1:
            s["offbeat_chords"] = True
        if i % 9 == 7:
            s["kick3"] = False
            s["ride"] = True
        s["program"] = [0, 4, 24, 16, 5][i % 5]
        s["start"] = 0.0 if i % 3 != 1 else round(60.0 / s["bpm"] * (4.5 + i % 3), 3)  # mid-bar excerpts
        specs.append(s)
    return specs


# ---- MMA arrangements ----------------------------------------------------------------------------
# Songs arranged by MMA (Musical MIDI Accompaniment, Debian mma, GPL-2+, Bob van der Poel) from its
# standard groove library: drums, bass, comping and fills written by hand for each style, with its
# syncopations (bossa nova, samba, ska, salsa, funk, swing shuffle, waltzes, 6/8). The chord charts
# are written here. Each: (name, groove, MMA tempo, beats per bar, MMA quarters per beat, chords per
# bar, excerpt start in beats). MMA counts a 6/8 groove either in dotted quarters ("Time 2": one
# MMA quarter per beat) or in eighths ("Time 6": three per beat, its tempo in eighths).
CHARTS = {
    "pop": ["C", "Am", "F", "G", "C", "Am", "Dm7", "G7"],
    "jazz": ["Dm7", "G7", "Cmaj7", "Cmaj7", "Fm7", "Bb7", "Ebmaj7", "Ebmaj7", "Am7", "D7", "Gmaj7", "E7"],
    "minor": ["Am", "Am", "Dm", "E7", "Am", "F", "Dm", "E7"],
    "blues": ["C7", "F7", "C7", "C7", "F7", "F7", "C7", "C7", "G7", "F7", "C7", "G7"],
    "latin": ["Dm7", "G7", "Cmaj7", "A7", "Dm7", "G7", "Em7", "A7"],
}
MMA_SONGS = [
    ("mma_bossanova", "BossaNova", 132, 4, 1, "latin", 0),
    ("mma_samba", "Samba", 100, 4, 1, "latin", 6),
    ("mma_ska", "Ska", 150, 4, 1, "pop", 0),
    ("mma_salsa", "Salsa", 180, 4, 1, "minor", 9),
    ("mma_bvfunk", "BVFunk", 104, 4, 1, "minor", 0),
    ("mma_swing", "Swing", 160, 4, 1, "jazz", 2),
    ("mma_boogie", "BoggieWoggie", 120, 4, 1, "blues", 0),
    ("mma_tango", "Tango", 116, 4, 1, "minor", 5),
    ("mma_waltz", "Waltz", 150, 3, 1, "pop", 0),
    ("mma_jazzwaltz", "JazzWaltz", 170, 3, 1, "jazz", 4),
    ("mma_countrywaltz", "CountryWaltz", 120, 3, 1, "pop", 0),
    ("mma_latinwaltz", "LatinWaltz", 140, 3, 1, "latin", 7),
    ("mma_68march", "68March", 110, 2, 1, "pop", 0),
    ("mma_blues68", "Blues68", 200, 2, 3, "blues", 0),
    ("mma_68swing", "68Swing", 220, 2, 3, "jazz", 4),
]


def mma_song(groove, tempo, chart, bars, tmp, name):
    """A MidiFile arranged by MMA: `bars` bars of the chart, repeated."""
    src = os.path.join(tmp, name + ".mma")
    with open(src, "w") as f:
        f.write("Tempo %d\nGroove %s\n" % (tempo, groove))
        for b in range(bars):
            f.write("%d %s\n" % (b + 1, CHARTS[chart][b % len(CHARTS[chart])]))
    mp = os.path.join(tmp, name + "_src.mid")
    subprocess.run(["mma", src, "-f", mp], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return mido.MidiFile(mp)


def mma_grid(mid, per_bar, quarters_per_beat):
    """The arrangement with time signatures that say its bars: per_bar beats of one MMA quarter
    (n/4), or, counted in eighths (three MMA quarters a beat), as 6/8 with the eighths made
    eighths (ticks per quarter and tempo doubled: the same music)."""
    out = mido.MidiFile(ticks_per_beat=mid.ticks_per_beat * (2 if quarters_per_beat == 3 else 1), type=mid.type)
    for i, track in enumerate(mid.tracks):
        nt = mido.MidiTrack()
        if i == 0:
            num, den = (per_bar * 3, 8) if quarters_per_beat == 3 else (per_bar, 4)
            nt.append(mido.MetaMessage("time_signature", numerator=num, denominator=den, time=0))
        carry = 0
        for msg in track:
            if msg.type == "time_signature":
                carry += msg.time
                continue
            if msg.type == "set_tempo" and quarters_per_beat == 3:
                msg = msg.copy(tempo=msg.tempo * 2)
            nt.append(msg.copy(time=msg.time + carry))
            carry = 0
        out.tracks.append(nt)
    return out


def main():
    args = [a for i, a in enumerate(sys.argv[1:]) if not a.startswith("--") and (i == 0 or sys.argv[i] != "--only")]
    only = sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else None
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = args[0] if args else os.path.join(root, "devset")
    os.makedirs(out, exist_ok=True)
    manifest = []
    with tempfile.TemporaryDirectory() as tmp:
        jobs = []
        for s in generated_specs():
            notes = "generated: %d/%d at %g BPM%s%s%s%s" % (s["meter"][0], s["meter"][1], s["bpm"],
                ", tempo to %g BPM" % s["bpm_end"] if "bpm_end" in s else "", ", swing %.2f" % s["swing"] if s.get("swing") else "",
                ", pickup %d beat(s)" % s["pickup"] if s.get("pickup") else "", ", excerpt from %.3f s (mid-bar)" % s["start"] if s["start"] else "")
            jobs.append((s["name"], lambda s=s: generate(s), s["start"], "generated by tools/corpus/build_devset.py", "CC0-1.0", notes, False))
        starts = [0.0, 10.3, 0.0, 21.7, 5.2, 0.0, 13.9, 0.0, 7.4, 30.1]
        for k in range(10):
            path = "/usr/share/planetblupi/music/music%03d.mid" % k
            jobs.append(("blupi_%03d" % k, lambda p=path: mido.MidiFile(p), starts[k],
                         "Debian planetblupi-music-midi: " + path, "GPL-3.0-or-later (Daniel Roux, EPSITEC SA & Denis Dumoulin)",
                         "30 s excerpt from %.1f s" % starts[k], True))
        # abc2midi writes no partial first bar, so a tune with an anacrusis gets bar lines from
        # tick 0 that are wrong: only tunes checked to start on a full bar are listed.
        for abc, x in (("araber", 47),):
            path = "/usr/share/doc/abcmidi/examples/%s.abc" % abc

            def load(path=path, x=x, abc=abc):
                mp = os.path.join(tmp, abc + "_src.mid")
                subprocess.run(["abc2midi", path, str(x), "-o", mp], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                return mido.MidiFile(mp)
            jobs.append(("abc_" + abc, load, 0.0, "Debian abcmidi examples: %s tune X:%d via abc2midi" % (path, x),
                         "GPL-2.0-or-later (abcmidi authors)", "abc tune", False))
        for name, groove, tempo, per_bar, qpb, chart, start_beats in MMA_SONGS:
            beat_s = 60.0 / tempo * qpb
            bars = int((SECONDS + start_beats * beat_s) / (beat_s * per_bar)) + 3

            def load(groove=groove, tempo=tempo, chart=chart, bars=bars, name=name, per_bar=per_bar, qpb=qpb):
                return mma_grid(mma_song(groove, tempo, chart, bars, tmp, name), per_bar, qpb)
            meter = "%d/4" % per_bar if qpb == 1 and groove != "68March" else "6/8"
            jobs.append((name, load, round(start_beats * beat_s, 3),
                         "Debian mma: groove %s (/usr/share/mma/lib/stdlib), %s chart written here, MMA tempo %d" % (groove, chart, tempo),
                         "GPL-2.0-or-later (MMA, Bob van der Poel); chart CC0-1.0",
                         "MMA arrangement in %s at %.0f BPM%s" % (meter, 60.0 / beat_s,
                                                                   ", excerpt from %.3f s" % (start_beats * beat_s) if start_beats else ""), False))
        for name, load, start, source, licence, notes, align in jobs:
            if only and name != only:
                continue
            try:
                y, gt = make_entry(name, load(), start, source, licence, notes, tmp, align)
            except (OSError, subprocess.CalledProcessError) as e:
                print("skipped %s: %s" % (name, e), file=sys.stderr)
                continue
            if len(gt["beats"]) < 16:
                print("skipped %s: only %d beats" % (name, len(gt["beats"])), file=sys.stderr)
                continue
            sf.write(os.path.join(out, name + ".flac"), y, SR, subtype="PCM_16")
            with open(os.path.join(out, name + ".gt.json"), "w") as f:
                json.dump(gt, f, indent=1)
            manifest.append({"name": name, "meter": gt["meter"], "origin": source, "licence": licence, "notes": notes})
            print("%-14s meter %d  %3d beats  %s" % (name, gt["meter"], len(gt["beats"]), notes))
    if not only:
        with open(os.path.join(out, "manifest.json"), "w") as f:
            json.dump(manifest, f, indent=1)


if __name__ == "__main__":
    main()
