#!/usr/bin/python3
"""Rebuilds tests/data/corpus/ and tests/data/dance/ from the full audio corpus and the raw dance
data: the few clips the test suite needs, each fixture reduced to the arrays the tests read.

usage: tests/data/update.py CORPUS_DIR DANCE_RAW_DIR

The arrays are copied unchanged from the corpus' librosa 0.9.2 fixtures (they describe the
whole clip, so the clips are copied whole too, never cut: a shortened clip would need fixtures
recomputed by librosa). Clips used only by the segmentation test keep their fixture arrays
and leave their audio out. tests/data/README.md lists every file with its source and licence.
"""
import os
import shutil
import sys

import numpy as np

# Arrays of <clip>.ref.npz that the tests read (tests/audio/test_corpus.cpp, tests/phrase/test_segment.cpp).
ANALYSIS_KEYS = ["y_head", "y_mid", "y_tail", "S", "S_db", "onset_env", "tempo", "beat_frames", "beat_times",
                 "tempogram_mean", "beat_localscore", "beat_cumscore"]
SEGMENT_KEYS = ["seg_Csync", "seg_Msync", "seg_R", "seg_Rf", "seg_path_sim", "seg_A", "seg_evals", "seg_evecs_k",
                "seg_X", "seg_ids", "seg_bound_beats", "S", "seg_beats"]

# clip -> (audio file or None, fixture keys)
CLIPS = {
    "edge_silence_2s": ("edge_silence_2s.wav", ANALYSIS_KEYS),
    "edge_short_0p5s": ("edge_short_0p5s.wav", ANALYSIS_KEYS),
    "edge_speech_8k_mono": ("edge_speech_8k_mono.wav", ANALYSIS_KEYS),
    "edge_clipped_noise": ("edge_clipped_noise.wav", ANALYSIS_KEYS),
    "edge_hires_96k": ("edge_hires_96k.flac", ANALYSIS_KEYS + SEGMENT_KEYS),
    "midi_say_what": ("midi_say_what.flac", ANALYSIS_KEYS + SEGMENT_KEYS),
    "midi_city_blues": (None, SEGMENT_KEYS),
    "supertux_chipdisko": (None, SEGMENT_KEYS),
    "lincity_pronobozo": (None, SEGMENT_KEYS),
    "etr_race1": (None, SEGMENT_KEYS),
}
DANCE = ["cmu/solo/94_01.bvh.gz"]


def main():
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    corpus, dance = sys.argv[1], sys.argv[2]
    here = os.path.dirname(os.path.abspath(__file__))
    out = os.path.join(here, "corpus")
    os.makedirs(out, exist_ok=True)
    for clip, (audio, keys) in CLIPS.items():
        with np.load(os.path.join(corpus, clip + ".ref.npz")) as z:
            arrays = {k: z[k] for k in dict.fromkeys(keys) if k in z.files}
        np.savez_compressed(os.path.join(out, clip + ".ref.npz"), **arrays)
        extra = [clip + ".ref.json"]
        if audio:
            extra.append(audio)
            extra += [clip + s for s in (".gt.json", ".melody.csv") if os.path.exists(os.path.join(corpus, clip + s))]
        for f in extra:
            shutil.copyfile(os.path.join(corpus, f), os.path.join(out, f))
    for f in DANCE:
        os.makedirs(os.path.join(here, "dance"), exist_ok=True)
        shutil.copyfile(os.path.join(dance, f), os.path.join(here, "dance", os.path.basename(f)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
