#!/usr/bin/python3
"""Self-supervised pre-training of the encoder E with D1, D2 and D3 (the paper's pre-training),
for the demo model's small configuration.

    pretrain.py --analysis DIR --library models/demo_library --out pretrained.pt
                [--steps 700 --batch 24 --lr 2e-3 --seed 1 --threads 1 --log losses.jsonl]
                [--stop-after N] [--checkpoint-every 50]

--steps is the length of the cosine learning-rate schedule; --stop-after N ends the run after N
of them (default: all). Every --checkpoint-every steps (and at the end) the checkpoint is
rewritten to --out (atomically) with the steps done in its metadata, so a run can be stopped at
any checkpoint and exported: the checkpoint of step N of a run is the same as the final one of
the same command with --stop-after N (same seed, same thread count; by
construction: saving touches no random state).

Samples are beat-aligned spans of 6-16 beats of the training songs (demo_data.TRAIN), cut
afresh every step, each resized to the 128x128 encoder input exactly as phrase/phrase_tensor.h
does. Targets, per sample:
  D1 mel:    the input itself (MSE);
  D2 melody: m2d-analyze's f0 at the 128 step centres as (MIDI - 60) / 12, MSE on voiced steps;
  D3 rhythm: 1 at the step holding a music beat, 0.5 at its neighbours, 0 elsewhere (BCE).
Loss = mel + melody + rhythm. Everything is seeded (NumPy PCG64, torch.manual_seed, --threads, default 1),
so the same command on the same analysis gives the same weights. The output is a
{"config", "state_dict", "metadata"} checkpoint that tools/convert.py turns into .m2dw; P is
torch's default initialisation (m2d-coascent trains it), K and the dance ids/names/beats are the
library's, so the loader's library check passes.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))
import demo_data  # noqa: E402
from m2d_torch import M2D, M2DConfig  # noqa: E402


def targets(song: demo_data.Song, start: float, end: float):
    steps = demo_data.FRAMES
    centres = start + (np.arange(steps) + 0.5) * (end - start) / steps
    k = np.clip(np.floor(centres / song.melody_hop + 0.5).astype(np.int64), 0, len(song.f0_hz) - 1)
    f0, voiced = song.f0_hz[k], song.voiced[k] & (song.f0_hz[k] > 0)
    melody = np.where(voiced, (12 * np.log2(np.maximum(f0, 1e-3) / 440.0) + 69 - 60) / 12, 0).astype(np.float32)
    rhythm = np.zeros(steps, np.float32)
    for t in song.beats[(song.beats >= start) & (song.beats < end)]:
        i = min(int((t - start) / (end - start) * steps), steps - 1)
        for j, v in ((i - 1, 0.5), (i + 1, 0.5), (i, 1.0)):
            if 0 <= j < steps:
                rhythm[j] = max(rhythm[j], v)
    return melody, voiced.astype(np.float32), rhythm


def batch(songs, weights, rng, n):
    xs, mels, masks, rhys = [], [], [], []
    while len(xs) < n:
        s = songs[rng.choice(len(songs), p=weights)]
        if len(s.beats) < 8:
            continue
        length = int(rng.integers(6, 17))
        i = int(rng.integers(0, max(1, len(s.beats) - length)))
        j = min(i + length, len(s.beats) - 1)
        start, end = float(s.beats[i]), float(s.beats[j])
        xs.append(demo_data.window_tensor(s, start, end))
        m, v, r = targets(s, start, end)
        mels.append(m), masks.append(v), rhys.append(r)
    t = lambda a: torch.from_numpy(np.stack(a))  # noqa: E731
    return t(xs)[:, None], t(mels)[:, None], t(masks)[:, None], t(rhys)[:, None]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--analysis", required=True, help="folder of <song>.json/.meldb.npy/.onset.npy")
    ap.add_argument("--library", required=True, help="dance library folder (K and dance ids)")
    ap.add_argument("--out", required=True, help="checkpoint .pt")
    ap.add_argument("--steps", type=int, default=700)
    ap.add_argument("--batch", type=int, default=24)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--stop-after", type=int, help="stop after this many steps of the --steps schedule")
    ap.add_argument("--checkpoint-every", type=int, default=50, help="rewrite --out every N steps")
    ap.add_argument("--log", help="losses as JSON lines (also printed every --log-every steps)")
    ap.add_argument("--log-every", type=int, default=25)
    a = ap.parse_args()

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    with open(os.path.join(a.library, "library.json")) as f:
        lib = json.load(f)["phrases"]
    cfg = M2DConfig.small(k=len(lib))
    model = M2D(cfg)
    songs = [demo_data.load_song(a.analysis, n) for n in demo_data.TRAIN]
    dur = np.array([s.duration for s in songs])
    weights = dur / dur.sum()
    params = [p for n, p in model.named_parameters() if not n.startswith("predictor.")]
    opt = torch.optim.Adam(params, lr=a.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=a.steps)
    log = open(a.log, "w") if a.log else None
    model.train()
    t0 = time.time()
    run = np.zeros(4)
    last = min(a.steps, a.stop_after) if a.stop_after else a.steps

    def save(done: int):
        # BN running statistics of P were never updated (P saw no data); m2d-coascent trains P.
        metadata = {
            "m2d.model.id": "m2d-demo-small",
            "m2d.model.dance_ids": [p["id"] for p in lib],
            "m2d.model.dance_names": [p["name"] for p in lib],
            "m2d.model.dance_beats": [int(p["beats"]) for p in lib],
            "m2d.train.pretrain": f"tools/train/pretrain.py seed {a.seed}, {done} of {a.steps} steps "
                                  f"(cosine lr {a.lr}) x {a.batch}, {a.threads} thread(s), "
                                  f"songs {','.join(demo_data.TRAIN)}",
        }
        tmp = a.out + ".tmp"
        torch.save({"config": cfg.to_dict(), "state_dict": model.state_dict(), "metadata": metadata}, tmp)
        os.replace(tmp, a.out)

    for step in range(1, last + 1):
        x, mel_t, mask, rhy_t = batch(songs, weights, rng, a.batch)
        out = model(x)
        l_mel = F.mse_loss(out["mel"], x)
        l_melody = ((out["melody"] - mel_t) ** 2 * mask).sum() / mask.sum().clamp(min=1)
        l_rhythm = F.binary_cross_entropy(out["rhythm"].clamp(1e-6, 1 - 1e-6), rhy_t)
        loss = l_mel + l_melody + l_rhythm
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        run += np.array([loss.item(), l_mel.item(), l_melody.item(), l_rhythm.item()])
        if step % a.log_every == 0 or step == last:
            n = a.log_every if step % a.log_every == 0 else step % a.log_every
            rec = {"step": step, "loss": run[0] / n, "mel": run[1] / n, "melody": run[2] / n, "rhythm": run[3] / n,
                   "seconds": round(time.time() - t0, 1)}
            print(json.dumps(rec), flush=True)
            if log:
                log.write(json.dumps(rec) + "\n")
                log.flush()
            run[:] = 0
        if a.checkpoint_every and step % a.checkpoint_every == 0 and step != last:
            save(step)
    save(last)
    print(f"pretrain.py: wrote {a.out} after {last} steps, {time.time() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
