#!/usr/bin/env python3
"""Synthetic songs whose beats and bar lines are known exactly, as NumPy arrays at 22050 Hz:
click-and-chord songs in any meter and a drum-kit song. The beat network's training set
(make_training_set.py --synthetic) and its test (tests/audio/test_beat_net.py) build them here.
Each returns (samples, beat times in s, bar position of each beat 1..meter, meter); samples are
not normalised."""
import numpy as np

SYNTH_SR = 22050


def click_song(rng, meter, pickup, period, seconds, sub):
    """Beats every period s, bar lines every meter beats after pickup beats: a low drum and a new
    chord on each downbeat, a click on every beat, sub - 1 softer clicks between beats (6/8: 3)."""
    n = int(seconds * SYNTH_SR)
    y = np.zeros(n)

    def add(t0, dur, f):
        a, b = int(t0 * SYNTH_SR), min(n, int(t0 * SYNTH_SR) + int(dur * SYNTH_SR))
        if b > a:
            y[a:b] += f(np.arange(b - a) / SYNTH_SR)
    roots = rng.choice([220.0, 174.61, 261.63, 196.0, 146.8, 246.9], 4, replace=False)
    beats, pos = [], []
    t0, k = rng.uniform(0.1, 0.6), 0
    while t0 + k * period <= seconds - 0.5:
        t = t0 + k * period
        p = (k - pickup) % meter + 1
        beats.append(t)
        pos.append(p)
        if p == 1:
            add(t, 0.25, lambda u: 0.9 * np.sin(2 * np.pi * 55 * u) * np.exp(-u * 18))
            r = roots[((k - pickup) // meter) % 4]
            add(t, meter * period, lambda u: 0.08 * sum(np.sin(2 * np.pi * r * m * u) for m in (1, 1.26, 1.5)) * np.exp(-u * 0.8))
        add(t, 0.03, lambda u: 0.5 * rng.standard_normal(len(u)) * np.exp(-u * 150))
        for j in range(1, sub):
            add(t + j * period / sub, 0.02, lambda u: 0.2 * rng.standard_normal(len(u)) * np.exp(-u * 200))
        k += 1
    return y, beats, pos, meter


def drum_song(rng, bpm, seconds, first_beat=None):
    """Kick on 1 and 3, snare on 2 and 4, a closed hi-hat on every eighth, a chord per 4-beat bar;
    the first beat at first_beat s (None: drawn from rng, 0.2-0.8 s)."""
    n, beat = int(seconds * SYNTH_SR), 60.0 / bpm
    y = np.zeros(n)
    t = np.arange(int(0.25 * SYNTH_SR)) / SYNTH_SR
    kick = np.sin(2 * np.pi * (50 + 60 * np.exp(-t * 30)) * t) * np.exp(-t * 12)
    snare = rng.standard_normal(len(t)) * np.exp(-t * 25) * 0.6
    hat = np.diff(rng.standard_normal(len(t)) * np.exp(-t * 80) * 0.15, prepend=0.0)
    beats = list(np.arange(rng.uniform(0.2, 0.8) if first_beat is None else first_beat, seconds - 0.5, beat))
    for i, b in enumerate(beats):
        k = int(b * SYNTH_SR)
        hit = kick if i % 2 == 0 else snare
        y[k:k + len(hit)] += hit[:n - k]
        for off in (0.0, 0.5):
            j = int((b + off * beat) * SYNTH_SR)
            y[j:j + len(hat)] += hat[:n - j]
        if i % 4 == 0:
            tt = np.arange(min(int(4 * beat * SYNTH_SR), n - k)) / SYNTH_SR
            y[k:k + len(tt)] += 0.1 * sum(np.sin(2 * np.pi * f * tt) for f in (261.6, 329.6, 392.0)) * np.exp(-tt)
    return y, beats, [i % 4 + 1 for i in range(len(beats))], 4
