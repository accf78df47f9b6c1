#!/usr/bin/env python3
"""A truncated file through the tools: m2d-analyze and m2d-infer read it as far as it goes, exit 0,
print the warning on stderr and put it in the JSON's "warnings" (by file name); m2d.analyze and
m2d.Pipeline.choreograph (when the module is built) warn with a RuntimeWarning.

usage: truncated_audio.py BIN_DIR SOURCE_DIR"""
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import warnings

bin_dir, src = sys.argv[1], sys.argv[2]
tmp = tempfile.mkdtemp(prefix="m2d-truncated-")
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)


def write_cut_wav(path, seconds=16.0, sr=22050, keep=0.5):
    """16-bit mono WAV whose header promises `seconds`, holding only the first `keep` of the data."""
    n = int(seconds * sr)
    frames = bytearray()
    for i in range(int(n * keep)):
        t = i / sr
        beat = t % 0.5
        x = 0.3 * math.sin(2 * math.pi * 440 * t) + (0.6 * math.exp(-beat * 200) if beat < 0.02 else 0)
        frames += struct.pack("<h", int(max(-1, min(1, x)) * 32767))
    header = b"RIFF" + struct.pack("<I", 36 + 2 * n) + b"WAVEfmt " + struct.pack("<IHHIIHH", 16, 1, 1, sr, 2 * sr, 2, 16)
    with open(path, "wb") as f:
        f.write(header + b"data" + struct.pack("<I", 2 * n) + bytes(frames))


try:
    song = os.path.join(tmp, "cut.wav")
    write_cut_wav(song)
    expect = "cut.wav: truncated: the header promises 352800 frames (16.000 s), the file holds 176400 frames (8.000 s)"

    out = os.path.join(tmp, "a.json")
    r = subprocess.run([os.path.join(bin_dir, "m2d-analyze"), song, "--json", out], capture_output=True, text=True)
    check(r.returncode == 0, f"m2d-analyze rc {r.returncode}: {r.stderr}")
    check(f"m2d-analyze: warning: {expect}" in r.stderr, f"m2d-analyze stderr: {r.stderr!r}")
    a = json.load(open(out))
    check(len(a["warnings"]) == 1 and a["warnings"][0].startswith(expect), f"analysis warnings: {a['warnings']}")
    check(abs(a["duration"] - 8.0) < 0.01, f"duration {a['duration']}")

    r = subprocess.run([os.path.join(bin_dir, "m2d-infer"), "--out-dir", tmp, song], capture_output=True, text=True)
    check(r.returncode == 0, f"m2d-infer rc {r.returncode}: {r.stderr}")
    check(f"m2d-infer: warning: {expect}" in r.stderr, f"m2d-infer stderr: {r.stderr!r}")
    c = json.load(open(os.path.join(tmp, "cut.json")))
    check(len(c["warnings"]) == 1 and c["warnings"][0].startswith(expect), f"choreography warnings: {c['warnings']}")

    intact = os.path.join(tmp, "intact.json")
    subprocess.run([os.path.join(bin_dir, "m2d-analyze"), os.path.join(src, "examples", "librosa_fishin.ogg"), "--json", intact],
                   check=True, capture_output=True)
    check(json.load(open(intact))["warnings"] == [], "an intact file has no warnings")

    try:
        import m2d
    except ImportError:
        m2d = None
        print("the m2d module is not built: its checks not run")
    if m2d:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            d = m2d.analyze(song)
            p = m2d.Pipeline().choreograph(song)
        texts = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
        check(len(texts) == 2 and all(t.startswith(expect) for t in texts), f"python warnings: {texts}")
        check(d["warnings"] == a["warnings"] and p["warnings"] == c["warnings"], "python results' warnings")
    print("ok:", expect)
finally:
    shutil.rmtree(tmp, ignore_errors=True)
sys.exit(1 if failures else 0)
