#!/usr/bin/env python3
"""No output of a run carries a path of the machine that made it: every tool runs from a deep
temporary folder, with absolute paths for all its inputs and outputs, and no byte of what it
writes (files and stdout) contains that folder's path.

usage: portable_outputs.py BIN_DIR SOURCE_DIR"""
import json
import os
import shutil
import subprocess
import sys
import tempfile

bin_dir, src = sys.argv[1], sys.argv[2]
tmp = tempfile.mkdtemp(prefix="m2d-portable-")
deep = os.path.join(tmp, "home", "someone", "projects", "dance-game", "build-42")
os.makedirs(deep)
failures = []


def run(tool, *args):
    r = subprocess.run([os.path.join(bin_dir, tool), *args], capture_output=True, cwd=deep, timeout=300)
    if r.returncode != 0:
        sys.exit(f"{tool} {' '.join(args)}: rc {r.returncode}\n{r.stderr.decode(errors='replace')}")
    return r.stdout


try:
    song = os.path.join(deep, "songs", "librosa_fishin.ogg")
    os.makedirs(os.path.dirname(song))
    shutil.copy(os.path.join(src, "examples", "librosa_fishin.ogg"), song)
    models = os.path.join(deep, "models")
    shutil.copytree(os.path.join(src, "models"), models)
    model, library = os.path.join(models, "demo.m2dw"), os.path.join(models, "demo_library")
    out = os.path.join(deep, "out")
    stdout = {}
    run("m2d-infer", "--model", model, "--library", library, "--out-dir", out, "--motion",
        "--plot", os.path.join(out, "timeline.svg"), "--html", os.path.join(out, "viewer.html"), song)
    run("m2d-infer", "--model", model, "--library", library, "--out-dir", os.path.join(out, "linked"),
        "--html", os.path.join(out, "linked", "viewer.html"), "--embed-audio", song)
    run("m2d-analyze", song, "--json", os.path.join(out, "analysis.json"), "--mel", os.path.join(out, "mel.npy"),
        "--mel-db", os.path.join(out, "mel_db.npy"), "--onset", os.path.join(out, "onset.npy"),
        "--phrase-tensors", os.path.join(out, "phrases.npy"))
    run("m2d-infer", "--model", model, "--input-tensor", os.path.join(out, "phrases.npy"),
        "--output-dir", os.path.join(out, "tensors"))
    choreo = os.path.join(out, "librosa_fishin.json")
    stdout["m2d-eval --choreography"] = run("m2d-eval", "--choreography", choreo, "--library", library, "--random-trials", "1")
    stdout["m2d-eval --motion"] = run("m2d-eval", "--motion", os.path.join(out, "librosa_fishin.joints.npy"),
                                      "--audio", song)
    run("m2d-embed", "--model", model, "--out", os.path.join(out, "embed"), song)
    run("m2d-convert", "fp16", model, os.path.join(out, "demo_fp16.m2dw"))

    needles = {deep.encode(), os.path.realpath(deep).encode(), tmp.encode()}
    files = [os.path.join(d, f) for d, _, fs in os.walk(out) for f in fs]
    if len(files) < 15:
        failures.append(f"only {len(files)} outputs written: {files}")
    for path in files:
        data = open(path, "rb").read()
        if any(n in data for n in needles):
            failures.append(f"{os.path.relpath(path, deep)} contains the run's folder")
    for name, data in stdout.items():
        if any(n in data for n in needles):
            failures.append(f"stdout of {name} contains the run's folder")
    c = json.load(open(choreo))
    if c["source"] != "librosa_fishin.ogg" or c["model"]["file"] != "demo.m2dw" or c["library"]["file"] != "demo_library":
        failures.append(f"choreography names: source {c['source']!r}, model {c['model']}, library {c['library']}")
    if not c["model"]["checksum"].startswith("xxh64:") or not c["library"]["checksum"].startswith("xxh64:"):
        failures.append(f"checksums: {c['model']}, {c['library']}")
    print(f"checked {len(files)} output files and {len(stdout)} reports")
finally:
    shutil.rmtree(tmp, ignore_errors=True)

for f in failures:
    print("FAIL:", f)
sys.exit(1 if failures else 0)
