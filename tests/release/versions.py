#!/usr/bin/env python3
"""Every m2d-* tool answers --version with "m2d-<tool> <version>" and the file formats it uses,
exit 0, and that version is the project's (CMake's project(VERSION)).

usage: versions.py BIN_DIR VERSION"""
import os
import re
import subprocess
import sys

bin_dir, version = sys.argv[1], sys.argv[2]
tools = sorted(f for f in os.listdir(bin_dir) if f.startswith("m2d-") and os.access(os.path.join(bin_dir, f), os.X_OK))
expected = {"m2d-infer", "m2d-analyze", "m2d-convert", "m2d-coascent", "m2d-eval", "m2d-bench", "m2d-embed"}
missing = expected - set(tools)
if missing:
    sys.exit(f"not built: {sorted(missing)}")
for tool in tools:
    r = subprocess.run([os.path.join(bin_dir, tool), "--version"], capture_output=True, text=True, timeout=30)
    lines = r.stdout.splitlines()
    if r.returncode != 0 or not lines or lines[0] != f"{tool} {version}":
        sys.exit(f"{tool} --version: rc {r.returncode}, stdout {r.stdout!r}, stderr {r.stderr!r}; expected '{tool} {version}'")
    if len(lines) < 2 or not re.fullmatch(r"file formats: .+ \d+(, .+ \d+)*", lines[1]):
        sys.exit(f"{tool} --version: no 'file formats:' line: {r.stdout!r}")
    print(f"ok {tool}: {' | '.join(lines)}")
