#!/usr/bin/python3
"""What pretrain.py and rule_labels.py share: the corpus split of the demo model and the
m2d-analyze outputs of one song (`<song>.json`, `<song>.meldb.npy`, `<song>.onset.npy`, written
by build_demo.sh), and phrase windows cut from them exactly as phrase/phrase_tensor.h does.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import List

import numpy as np

# The corpus' music clips (no edge cases), split by song. Held out: never seen by pre-training
# nor by co-ascent; the demo clip is one of them so the bundled demo runs on unseen music.
HELD_OUT = ["librosa_fishin", "midi_say_what", "supertux_chipdisko", "warzone_track20"]
LABELLED = ["midi_city_blues", "midi_no_work_song", "etr_race1", "supertux_bossattack", "lincity_pronobozo"]
UNLABELLED = ["midi_ultimate_run", "midi_keep_on_rolling", "midi_freedoom_shawn3", "supertux_fortress_old",
              "supertux_tropicalbreeze", "supertux_jewels"]
TRAIN = LABELLED + UNLABELLED

NORM_OFFSET, NORM_SCALE = -40.0, 40.0  # m2d.input.norm_offset / norm_scale (the file's defaults)
FRAMES = 128


@dataclass
class Song:
    name: str
    sample_rate: int
    hop_length: int
    duration: float
    tempo: float
    beats: np.ndarray        # seconds
    phrases: List[dict]      # m2d-analyze's phrases (start, end, beats, ...)
    mel_db: np.ndarray       # [frames, n_mels] dB (ref max), time first as the encoder reads it
    onset: np.ndarray        # [frames] onset strength
    melody_hop: float
    f0_hz: np.ndarray
    voiced: np.ndarray

    def frame_range(self, start: float, end: float):
        """phrase_frames() of phrase/phrase_tensor.h: rounded, clamped, at least one frame."""
        n = self.mel_db.shape[0]
        first = int(np.floor(start * self.sample_rate / self.hop_length + 0.5))
        last = int(np.floor(end * self.sample_rate / self.hop_length + 0.5))
        first = min(max(first, 0), n - 1)
        last = min(max(last, first + 1), n)
        return first, last


def load_song(analysis_dir: str, name: str) -> Song:
    base = os.path.join(analysis_dir, name)
    with open(base + ".json") as f:
        j = json.load(f)
    mel_db = np.load(base + ".meldb.npy").astype(np.float32).T.copy()
    m = j["melody"]
    return Song(name=name, sample_rate=int(j["sample_rate"]), hop_length=int(j["hop_length"]),
                duration=float(j["duration"]), tempo=float(j["tempo"]), beats=np.asarray(j["beats"], np.float64),
                phrases=list(j["phrases"]), mel_db=mel_db, onset=np.load(base + ".onset.npy").astype(np.float32),
                melody_hop=float(m["hop_seconds"]), f0_hz=np.asarray(m["f0_hz"], np.float32),
                voiced=np.asarray(m["voiced"], bool))


def resize_time(x: np.ndarray, rows: int = FRAMES) -> np.ndarray:
    """torch interpolate(mode="linear", align_corners=False) on axis 0 (half-pixel centres)."""
    n = x.shape[0]
    src = (np.arange(rows, dtype=np.float64) + 0.5) * (n / rows) - 0.5
    src = np.clip(src, 0.0, None)
    i0 = np.minimum(np.floor(src).astype(np.int64), n - 1)
    i1 = np.minimum(i0 + 1, n - 1)
    w = (src - i0)[:, None]
    return ((1 - w) * x[i0] + w * x[i1]).astype(np.float32)


def window_tensor(song: Song, start: float, end: float) -> np.ndarray:
    """The encoder input [128, n_mels] of the span [start, end) seconds."""
    first, last = song.frame_range(start, end)
    return (resize_time(song.mel_db[first:last]) - NORM_OFFSET) / NORM_SCALE


def random_phrasing(song: Song, rng: np.random.Generator, min_beats: int = 6, max_beats: int = 16):
    """A song cut into consecutive beat-aligned spans of min..max beats, from a random first beat
    among the first few: more phrase-like samples than the single phrasing m2d-analyze gives.
    Returns [(start_s, end_s, first_beat, end_beat)]."""
    b = song.beats
    if len(b) < min_beats + 1:
        return []
    spans, i = [], int(rng.integers(0, min(4, len(b) - min_beats)))
    while i + min_beats < len(b):
        n = int(rng.integers(min_beats, max_beats + 1))
        j = min(i + n, len(b) - 1)
        if len(b) - 1 - j < min_beats:  # a short tail joins this span, as the phrase cutter does
            j = len(b) - 1
        spans.append((float(b[i]), float(b[j]), i, j))
        i = j
    return spans
