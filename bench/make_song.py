#!/usr/bin/env python3
"""Writes a synthetic 'song' for the benchmarks and tests: 44.1 kHz stereo 16-bit WAV, drums at
BPM (default 120) plus a chord pad, deterministic (numpy seed SEED, default 0; a non-zero seed
also transposes the chords). Usage: make_song.py OUT.wav [seconds] [bpm] [seed]"""
import sys
import numpy as np
import scipy.io.wavfile

out = sys.argv[1]
seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 180.0
bpm = float(sys.argv[3]) if len(sys.argv) > 3 else 120.0
seed = int(sys.argv[4]) if len(sys.argv) > 4 else 0
sr = 44100
n = int(seconds * sr)
rng = np.random.default_rng(seed)
t = np.arange(n) / sr
y = np.zeros((n, 2))
beat = 60.0 / bpm
for k in range(int(seconds / beat)):
    s = int(k * beat * sr)
    m = min(n - s, 4000)
    env = np.exp(-np.arange(m) / 400.0)
    hit = (rng.standard_normal(m) * 0.3 + np.sin(2 * np.pi * 60 * np.arange(m) / sr)) * env
    y[s:s + m, 0] += hit * (1.0 if k % 2 == 0 else 0.6)
    y[s:s + m, 1] += hit * (0.8 if k % 2 == 0 else 0.7)
chords = [f * 2 ** ((seed % 7) / 12.0) for f in (220.0, 261.63, 329.63, 196.0)]
for i, f in enumerate(chords * int(seconds / 8 + 1)):
    s, e = int(i * 2.0 * sr), min(n, int((i + 1) * 2.0 * sr))
    if s >= n:
        break
    tt = t[s:e]
    pad = sum(np.sin(2 * np.pi * f * r * tt) / (j + 1) for j, r in enumerate((1, 1.25, 1.5, 2)))
    y[s:e, 0] += 0.1 * pad
    y[s:e, 1] += 0.1 * np.roll(pad, 50)
y /= np.abs(y).max() * 1.12
scipy.io.wavfile.write(out, sr, (y * 32767).astype(np.int16))
