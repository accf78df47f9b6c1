#!/usr/bin/python3
"""The beat network (audio/beat_net.h) against a NumPy twin written from its weight files
(audio/beat_net_member_*.inc, the ensemble's members) and docs/beats.md: m2d-analyze's
--beat-activation on a synthetic drum-and-chord song equals the twin's activations (beat and
downbeat: the members' mean), and the beat activation peaks on the song's beats and not on its
off-beat hi-hats.

    /usr/bin/python3 tests/audio/test_beat_net.py BIN_DIR SOURCE_DIR"""
import glob
import os
import re
import subprocess
import sys
import tempfile

import numpy as np
import soundfile as sf

bin_dir, src = sys.argv[1], sys.argv[2]
sys.path.insert(0, os.path.join(src, "tools", "beat_net"))
from synthetic_songs import drum_song  # noqa: E402
SR, HOP = 22050, 512


def weights(path):
    text = open(path).read()
    ints = {k: int(v) for k, v in re.findall(r"(kBeatNet\w+) = (\d+)", text)}
    arrays = {}
    for name, body in re.findall(r"constexpr (?:float|int) (kBeatNet\w+)\[\d+\] = \{([^}]*)\}", text):
        arrays[name] = np.array([float(v.rstrip("f")) for v in body.split(",")])
    return ints, arrays


def conv(x, w, b, dilation):
    """torch.nn.Conv1d over x [T, in] with weight [out, in, taps] (taps centred), zero padding."""
    out_ch, in_ch, taps = w.shape
    T = len(x)
    y = np.tile(b, (T, 1))
    for k in range(taps):
        shift = (k - taps // 2) * dilation
        src_t = np.arange(T) + shift
        ok = (src_t >= 0) & (src_t < T)
        y[ok] += x[src_t[ok]] @ w[:, :, k].T
    return y


def twin(mel, ints, a):
    """[2, T]: beat and downbeat activation, from the weight file alone."""
    bands, ch, blocks = ints["kBeatNetBands"], ints["kBeatNetChannels"], ints["kBeatNetBlocks"]
    d = 10.0 * np.log10(np.maximum(mel.astype(np.float64), 1e-10))
    p = d.reshape(bands, -1, d.shape[1]).mean(axis=1)
    top = p.max()
    p = np.maximum(p, top - 80.0)
    flux = np.zeros_like(p)
    flux[:, 1:] = np.maximum(0.0, p[:, 1:] - p[:, :-1])
    flux /= flux.mean() + 1e-6
    x = np.concatenate([flux, (p - top) / 80.0 + 1.0]).T            # [T, 2 bands]
    h = np.maximum(0.0, conv(x, a["kBeatNetInW"].reshape(ch, 2 * bands, 3), a["kBeatNetInB"], 1))
    dil_w, dil_b = a["kBeatNetDilW"].reshape(blocks, ch, ch, 3), a["kBeatNetDilB"].reshape(blocks, ch)
    mix_w, mix_b = a["kBeatNetMixW"].reshape(blocks, ch, ch, 1), a["kBeatNetMixB"].reshape(blocks, ch)
    for k, dil in enumerate(a["kBeatNetDilations"].astype(int)):
        h = h + conv(np.maximum(0.0, conv(h, dil_w[k], dil_b[k], dil)), mix_w[k], mix_b[k], 1)
    logits = conv(h, a["kBeatNetHeadW"].reshape(2, ch, 1), a["kBeatNetHeadB"], 1)
    return (1.0 / (1.0 + np.exp(-logits))).T


def song(bpm=112.0, seconds=16.0):
    """Kick on 1 and 3, snare on 2 and 4, closed hi-hat on every eighth, a chord per bar
    (tools/beat_net/synthetic_songs.py, the training set's drum-kit song, with its own seed)."""
    y, beats, _, _ = drum_song(np.random.default_rng(7), bpm, seconds, first_beat=0.5)
    return (y / np.abs(y).max() * 0.8).astype(np.float32), np.asarray(beats)


def main():
    members = [weights(p) for p in sorted(glob.glob(os.path.join(src, "audio", "beat_net_member_*.inc")))]
    assert len(members) >= 1, "no beat network member files in audio/"
    with tempfile.TemporaryDirectory(prefix="m2d_beat_net_") as tmp:
        y, beats = song()
        wav = os.path.join(tmp, "song.wav")
        sf.write(wav, y, SR)
        mel_path, act_path = os.path.join(tmp, "mel.npy"), os.path.join(tmp, "act.npy")
        subprocess.run([os.path.join(bin_dir, "m2d-analyze"), wav, "--json", os.path.join(tmp, "a.json"), "--mel", mel_path,
                        "--beat-activation", act_path, "--threads", "1"], check=True, stdout=subprocess.DEVNULL)
        mel, act = np.load(mel_path), np.load(act_path)
    ref = np.mean([twin(mel, ints, arrays) for ints, arrays in members], axis=0)
    act_beat, act_down = act
    assert act.shape == ref.shape, (act.shape, ref.shape)
    diff = np.max(np.abs(ref - act))
    print("activation: %d frames, max |m2d - twin| = %.2e" % (act.shape[1], diff))
    assert diff < 1e-4, "the C++ activation differs from the NumPy twin by %g" % diff
    fps = SR / HOP
    def at(curve, times):
        return np.mean([curve[max(0, f - 1):f + 2].max() for f in np.round(times * fps).astype(int)])
    beats_index = np.arange(1, len(beats) - 1)
    beats = beats[1:-1]
    on, off = at(act_beat, beats), at(act_beat, beats + 30 / 112)
    print("beat activation: %.3f on the beats, %.3f on the off-beat hi-hats" % (on, off))
    assert on > 0.3 and on > 4 * off, "the beat activation does not mark the beats"
    downs, others = at(act_down, beats[beats_index % 4 == 0]), at(act_down, beats[beats_index % 4 != 0])
    print("downbeat activation: %.3f on the bar lines (a new chord), %.3f on the other beats" % (downs, others))
    assert downs > 2 * others, "the downbeat activation does not mark the bar lines"
    print("ok")


if __name__ == "__main__":
    main()
