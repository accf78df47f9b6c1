#!/usr/bin/env python3
"""The Python module against the tools it mirrors:
  m2d.analyze            == m2d-analyze --json   (the bundled clip, a generated clip, options)
  m2d.Model(p).run(x)    == m2d-infer --input-tensor (every output file)
  m2d.Pipeline().choreograph(song) == m2d-infer's JSON (the bundled model and library)
  errors: m2d.Error (a RuntimeError) with .status and the tools' message.

usage: test_module.py BIN_DIR SOURCE_DIR     (PYTHONPATH holds build/python)
Exit 77 (ctest: not run) when the module was not built (the sanitizer build leaves it out)."""
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import wave

import numpy as np

try:
    import m2d
except ImportError as e:
    print(f"the m2d module is not built ({e}): not run")
    sys.exit(77)

bin_dir, src = sys.argv[1], sys.argv[2]
clip = os.path.join(src, "examples", "librosa_fishin.ogg")
tmp = tempfile.mkdtemp(prefix="m2d-python-")
failures = []
TIMINGS = ("seconds", "cpu_seconds")  # wall and CPU times differ run to run


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)


def plain(v):
    """numpy arrays back to the lists the JSON holds."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    if isinstance(v, list):
        return [plain(x) for x in v]
    return v


def same(a, b, path="", rel=0.0):
    """Equal as JSON values (floats exactly, or to rel)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return f"{path}: keys {sorted(set(a) ^ set(b))} differ"
        for k in a:
            r = same(a[k], b[k], f"{path}.{k}", rel)
            if r:
                return r
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: length {len(a)} vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            r = same(x, y, f"{path}[{i}]", rel)
            if r:
                return r
        return None
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        if a == b or (rel and math.isclose(a, b, rel_tol=rel, abs_tol=rel)):
            return None
        return f"{path}: {a} vs {b}"
    return None if a == b else f"{path}: {a!r} vs {b!r}"


def tool(name, *args):
    r = subprocess.run([os.path.join(bin_dir, name), *args], capture_output=True, text=True, timeout=300)
    return r


def write_song(path, seconds=12.0, sr=22050, bpm=120.0):
    """Clicks on a 120 BPM grid over a melody: a pulse to track, tones for the melody."""
    t = np.arange(int(seconds * sr)) / sr
    x = 0.2 * np.sin(2 * np.pi * 220 * t * (1 + 0.5 * (np.floor(t / 2) % 2)))
    for b in np.arange(0, seconds, 60 / bpm):
        i = int(b * sr)
        n = min(len(x) - i, int(0.03 * sr))
        x[i:i + n] += 0.8 * np.exp(-np.arange(n) / (0.005 * sr)) * np.sin(2 * np.pi * 1000 * np.arange(n) / sr)
    pcm = (np.clip(x, -1, 1) * 32767).astype("<i2")
    with wave.open(path, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(sr)
        w.writeframes(pcm.tobytes())


try:
    check(m2d.__version__ == tool("m2d-infer", "--version").stdout.split()[1], f"__version__ {m2d.__version__}")

    # ---- analyze == m2d-analyze --json ----
    song = os.path.join(tmp, "generated.wav")
    write_song(song)
    cases = [(clip, {}, []), (song, {}, []),
             (song, {"n_mels": 64, "hop_length": 256, "cap_rule": "strongest_onset", "trim": False},
              ["--n-mels", "64", "--hop-length", "256", "--cap-rule", "strongest_onset", "--no-trim"]),
             (song, {"beats": "librosa"}, ["--beats", "librosa"])]
    # The corpus clips the suite carries (tests/data/corpus), and the whole corpus when configured.
    corpus_dirs = [os.path.join(src, "tests", "data", "corpus")] + [d for d in sys.argv[3:] if d]
    seen = set()
    for d in corpus_dirs:
        for name in sorted(os.listdir(d)) if os.path.isdir(d) else []:
            stem, ext = os.path.splitext(name)
            if ext in (".wav", ".flac", ".ogg") and stem not in seen:
                seen.add(stem)
                cases.append((os.path.join(d, name), {}, []))
    for path, kwargs, flags in cases:
        out = os.path.join(tmp, "analysis.json")
        r = tool("m2d-analyze", path, "--json", out, *flags)
        check(r.returncode == 0, f"m2d-analyze {path}: {r.stderr}")
        want = json.load(open(out))
        got = m2d.analyze(path, **kwargs)
        if len(want["beats"]):  # an empty array has no element type to go by (silence): a list
            check(isinstance(got["beats"], np.ndarray) and got["beats"].dtype == np.float64, "beats is a float64 numpy array")
            check(isinstance(got["beat_frames"], np.ndarray) and got["beat_frames"].dtype == np.int64, "beat_frames is int64")
        for k in TIMINGS:
            want.pop(k, None)
            got.pop(k, None)
        diff = same(plain(got), want)
        check(diff is None, f"analyze({os.path.basename(path)}, {kwargs}) differs from m2d-analyze --json: {diff}")
        print(f"ok analyze {os.path.basename(path)} {kwargs}: {len(want['beats'])} beats, {len(want['phrases'])} phrases")

    # ---- Model.run == m2d-infer --input-tensor ----
    model_path = os.path.join(src, "models", "demo.m2dw")
    x = np.random.default_rng(7).standard_normal((3, 1, 128, 128)).astype(np.float32)
    np.save(os.path.join(tmp, "x.npy"), x)
    r = tool("m2d-infer", "--model", model_path, "--input-tensor", os.path.join(tmp, "x.npy"), "--output-dir", os.path.join(tmp, "t"))
    check(r.returncode == 0, f"m2d-infer --input-tensor: {r.stderr}")
    model = m2d.Model(model_path)
    got = model.run(x)
    files = sorted(f[:-4] for f in os.listdir(os.path.join(tmp, "t")))
    check(sorted(got) == files, f"outputs {sorted(got)} vs files {files}")
    for name in files:
        want = np.load(os.path.join(tmp, "t", name + ".npy"))
        check(got[name].dtype == np.float32 and got[name].shape == want.shape, f"{name}: {got[name].dtype} {got[name].shape}")
        check(np.array_equal(got[name], want), f"{name}: max diff {np.abs(got[name] - want).max()}")
    check(np.array_equal(model.run(x.astype(np.float64))["logits"], got["logits"]), "float64 input gives the same logits")
    check(np.array_equal(model.run(x, threads=2)["logits"], got["logits"]), "threads=2 gives the same logits")
    print(f"ok Model.run: {files}")

    # ---- Pipeline().choreograph == m2d-infer ----
    r = tool("m2d-infer", "--out-dir", os.path.join(tmp, "c"), clip)
    check(r.returncode == 0, f"m2d-infer: {r.stderr}")
    want = json.load(open(os.path.join(tmp, "c", "librosa_fishin.json")))
    got = m2d.Pipeline().choreograph(clip)
    diff = same(plain(got), want)
    check(diff is None, f"Pipeline().choreograph differs from m2d-infer: {diff}")
    check(isinstance(got["phrases"][0]["beats"], np.ndarray), "phrase beats as numpy")
    explicit = m2d.Pipeline(model=model_path, library=os.path.join(src, "models", "demo_library"), top_k=2)
    check(len(explicit.choreograph(clip)["phrases"][0]["alternatives"]) == 2, "top_k=2")
    print(f"ok Pipeline.choreograph: {len(want['phrases'])} phrases")

    # ---- errors: m2d.Error with .status and the tools' messages ----
    def error_of(fn):
        try:
            fn()
        except m2d.Error as e:
            return e
        return None

    missing = os.path.join(tmp, "missing.ogg")
    e = error_of(lambda: m2d.analyze(missing))
    r = tool("m2d-analyze", missing, "--json", os.path.join(tmp, "no.json"))
    check(e is not None and isinstance(e, RuntimeError), "a missing file raises m2d.Error (a RuntimeError)")
    check(e is not None and r.stderr.strip() == f"m2d-analyze: {e}", f"message {e!s} vs tool {r.stderr!r}")
    check(e is not None and e.status == "io_error", f"status {getattr(e, 'status', None)}")
    junk = os.path.join(tmp, "junk.m2dw")
    open(junk, "wb").write(b"M2DW" + b"\0" * 60)
    e = error_of(lambda: m2d.Model(junk))
    r = tool("m2d-infer", "--model", junk, "--input-tensor", os.path.join(tmp, "x.npy"), "--output-dir", os.path.join(tmp, "u"))
    check(e is not None and e.status == "bad_file" and r.stderr.strip() == f"m2d-infer: {e}", f"bad model: {e!s} vs {r.stderr!r}")
    e = error_of(lambda: model.run(np.zeros((2, 1, 64, 128), np.float32)))
    check(e is not None and e.status == "bad_argument" and "shape [2,1,64,128], expected [N,1,128,128]" in str(e), f"bad shape: {e}")
    e = error_of(lambda: model.run(np.full((1, 1, 128, 128), np.nan, np.float32)))
    check(e is not None and "not finite" in str(e), f"NaN input: {e}")
    e = error_of(lambda: model.run(np.zeros((1, 1, 128, 128), np.int32)))
    check(e is not None and e.status == "bad_argument", f"int32 input: {e}")
    e = error_of(lambda: m2d.analyze(clip, n_mels=0))
    check(e is not None and e.status == "bad_argument", f"n_mels=0: {e}")
    try:
        m2d.analyze(clip, no_such_option=1)
        check(False, "an unknown option raises TypeError")
    except TypeError:
        pass
    e = error_of(lambda: m2d.Pipeline(library=os.path.join(tmp, "nowhere")))
    check(e is not None and e.status == "io_error" and "nowhere" in str(e), f"missing library: {e}")
    print("ok errors")
finally:
    shutil.rmtree(tmp, ignore_errors=True)

sys.exit(1 if failures else 0)
