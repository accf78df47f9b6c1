#!/usr/bin/python3
"""The bad-input matrix (issue 10, docs/errors.md): run the real m2d-* tools on generated bad
inputs and check, for every case, the exit code, the message (it starts with "m2d-<tool>: "
and names the object and the rule), that no sanitizer report or crash happened, and that no
output -- not even a temporary file -- is left behind where a case must fail. Batch cases
check that the good inputs of a batch still produce their outputs.

Big inputs (the 2-hour clip) are generated on the fly into a temporary folder, never committed.
The full disk is a 256 KiB tmpfs mounted for the case (root only; otherwise that case uses
/dev/full where the tool writes to a named file, and says so).

Usage: bad_input_matrix.py --bin BUILD/bin [--only ID,...] [--skip-slow] [--table]
  --table prints the markdown table of docs/errors.md from what the tools actually said.
Exit status: 0 all cases passed; 1 a case failed; 77 (ctest SKIP) some tool is not built yet
and every case that could run passed.
"""
import argparse
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import time

import numpy as np

SANITIZER_MARKS = ("AddressSanitizer", "LeakSanitizer", "UndefinedBehaviorSanitizer", "runtime error:",
                   "terminate called", "Assertion", "Segmentation fault", "core dumped", "std::bad_alloc")
# Exit codes of common/error.h (m2d::exit_code).
OK, PARTIAL, BAD_ARGUMENT, BAD_FILE, IO_ERROR, UNSUPPORTED, OUT_OF_MEMORY = 0, 1, 2, 3, 4, 5, 6


class Expect:
    """What one run must do. rc: the exit code. msg: regexes the stderr must match; a failing
    run's stderr must also start with "m2d-<tool>: " unless prefix=False (a batch prints
    progress lines first). absent: paths that must not exist
    afterwards; no_tmp: folders that must hold no "*.tmp.*" leftovers; present: paths that must
    exist (JSON ones must parse); max_rss_mb: a bound on the tool's peak resident memory."""

    def __init__(self, argv, rc, msg=(), absent=(), present=(), no_tmp=(), max_rss_mb=None, timeout=300,
                 note="", prefix=True, xfail=None):
        self.argv, self.rc, self.msg, self.prefix = argv, rc, list(msg), prefix
        self.absent, self.present, self.no_tmp = list(absent), list(present), list(no_tmp)
        self.max_rss_mb, self.timeout, self.note = max_rss_mb, timeout, note
        # xfail: a known, documented defect (docs/errors.md, "Open"); the case is reported, does
        # not fail the run, and fails it as soon as it passes, so the marker can't go stale.
        self.xfail = xfail


class Case:
    def __init__(self, cid, kind, tool, what, fn, slow=False, root=False):
        self.id, self.kind, self.tool, self.what, self.fn, self.slow, self.root = cid, kind, tool, what, fn, slow, root


CASES = []


def case(cid, kind, tool, what, slow=False):
    def wrap(fn):
        CASES.append(Case(cid, kind, tool, what, fn, slow))
        return fn
    return wrap


class Ctx:
    def __init__(self, bin_dir, src, tmp, fixture):
        self.bin, self.src, self.tmp, self.fixture = bin_dir, src, tmp, fixture
        self._cache = {}
        self.mounts = []  # tmpfs mounts of the current case, unmounted after it
        self.case_id = ""

    def unmount_all(self):
        for d in reversed(self.mounts):
            subprocess.run(["umount", d])
        self.mounts = []

    def tool(self, name):
        return os.path.join(self.bin, "m2d-" + name)

    def path(self, *parts):
        """An input path (its folder is created). Inputs shared by cases live here."""
        p = os.path.join(self.tmp, *parts)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        return p

    def out(self, *parts):
        """An output path of the current case, in a folder of its own that is not created: a
        failing run must leave it absent or empty."""
        return os.path.join(self.tmp, "out", self.case_id, *parts)

    def cached(self, key, make):
        """Inputs several cases share (a valid model, a good clip) are made once per run."""
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]


# ---------------------------------------------------------------------------------------------
# Input generators

def write_wav(path, samples, rate, fmt="pcm16"):
    """samples: [frames, channels] float in [-1, 1] (values outside are kept for float WAVs).
    pcm16 or float32 (WAVE_FORMAT_IEEE_FLOAT); > 2 channels use WAVE_FORMAT_EXTENSIBLE."""
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    frames, ch = x.shape
    if fmt == "pcm16":
        data = np.clip(np.round(x * 32767), -32768, 32767).astype("<i2").tobytes()
        bits, tag = 16, 1
    else:
        data = x.astype("<f4").tobytes()
        bits, tag = 32, 3
    _write_wav_bytes(path, data, rate, ch, bits, tag)


def _write_wav_bytes(path, data, rate, ch, bits, tag, declared_bytes=None):
    block = ch * bits // 8
    if ch > 2:
        sub = (b"\x01\x00\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71" if tag == 1 else
               b"\x03\x00\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71")
        fmt = struct.pack("<HHIIHHHHI", 0xFFFE, ch, rate, rate * block, block, bits, 22, bits, 0) + sub
    else:
        fmt = struct.pack("<HHIIHH", tag, ch, rate, rate * block, block, bits)
    n = len(data) if declared_bytes is None else declared_bytes
    with open(path, "wb") as f:
        f.write(b"RIFF" + struct.pack("<I", 4 + 8 + len(fmt) + 8 + n) + b"WAVE")
        f.write(b"fmt " + struct.pack("<I", len(fmt)) + fmt)
        f.write(b"data" + struct.pack("<I", n))
        f.write(data)


def tone(seconds, rate, ch=1, freq=440.0, amp=0.5, clicks_bpm=120.0):
    """A sine with a click every beat, so that tempo and beats have something to find."""
    t = np.arange(int(round(seconds * rate))) / rate
    x = amp * np.sin(2 * np.pi * freq * t)
    period = 60.0 / clicks_bpm
    click = (np.mod(t, period) < 0.01) * 0.4 * np.sin(2 * np.pi * 2000 * t)
    x = np.clip(x + click, -1, 1)
    return np.repeat(x[:, None], ch, axis=1)


def write_long_wav(path, seconds, rate):
    """A long 16-bit mono WAV written in one-minute chunks (never all in memory here)."""
    frames = int(seconds * rate)
    with open(path, "wb") as f:
        fmt = struct.pack("<HHIIHH", 1, 1, rate, rate * 2, 2, 16)
        f.write(b"RIFF" + struct.pack("<I", 4 + 8 + len(fmt) + 8 + 2 * frames) + b"WAVE")
        f.write(b"fmt " + struct.pack("<I", len(fmt)) + fmt)
        f.write(b"data" + struct.pack("<I", 2 * frames))
        minute = tone(60, rate)[:, 0]
        pcm = np.round(minute * 32767).astype("<i2").tobytes()
        done = 0
        while done < frames:
            n = min(len(minute), frames - done)
            f.write(pcm[:2 * n])
            done += n


def write_npy(path, arr):
    np.save(path, arr)


def tmp_leftovers(folder):
    if not os.path.isdir(folder):
        return []
    return [n for n in os.listdir(folder) if ".tmp." in n]


# ---------------------------------------------------------------------------------------------
# Running one case

def run_measured(exp):
    """Runs with os.wait4 so that the peak RSS is this process's own."""
    start = time.time()
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "2")
    with tempfile.TemporaryFile() as ferr, tempfile.TemporaryFile() as fout:
        try:
            proc = subprocess.Popen(exp.argv, stdout=fout, stderr=ferr, env=env)
        except OSError as e:
            return None, "cannot start %s: %s" % (exp.argv[0], e), 0, 0.0
        deadline = start + exp.timeout
        rc, rss_kb = None, 0
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid == proc.pid:
                rc = os.waitstatus_to_exitcode(status)
                rss_kb = usage.ru_maxrss
                proc.returncode = rc
                break
            if time.time() > deadline:
                proc.kill()
                _, status, usage = os.wait4(proc.pid, 0)
                proc.returncode = -9
                rc = "timeout"
                break
            time.sleep(0.02)
        ferr.seek(0)
        err = ferr.read().decode(errors="replace")
    return rc, err, rss_kb, time.time() - start


def check(c, exp, rc, err, rss_kb):
    problems = []
    if rc == "timeout":
        problems.append("ran past its %d s limit" % exp.timeout)
    elif rc is None:
        problems.append(err)
    elif rc < 0:
        problems.append("killed by signal %d" % -rc)
    elif rc != exp.rc:
        problems.append("exit code %s, expected %d" % (rc, exp.rc))
    for mark in SANITIZER_MARKS:
        if mark in err:
            problems.append("stderr has '%s'" % mark)
    if exp.rc != OK and exp.prefix:
        prefix = "m2d-%s: " % c.tool
        if not err.startswith(prefix):
            problems.append("stderr does not start with '%s'" % prefix)
    for rx in exp.msg:
        if not re.search(rx, err):
            problems.append("stderr does not match /%s/" % rx)
    for p in exp.absent:
        if os.path.exists(p):
            problems.append("partial output left: %s" % p)
    for d in exp.no_tmp:
        left = tmp_leftovers(d)
        if left:
            problems.append("temporary files left in %s: %s" % (d, left))
    for p in exp.present:
        if not os.path.exists(p):
            problems.append("missing output %s" % p)
        elif p.endswith(".json"):
            try:
                with open(p) as f:
                    json.load(f)
            except ValueError as e:
                problems.append("output %s is not valid JSON: %s" % (p, e))
    if exp.max_rss_mb is not None and rss_kb / 1024.0 > exp.max_rss_mb:
        problems.append("peak RSS %.0f MB exceeds %d MB" % (rss_kb / 1024.0, exp.max_rss_mb))
    return problems


def first_line(err):
    for line in err.splitlines():
        if line.strip():
            return line.strip()
    return ""


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", required=True)
    ap.add_argument("--src", default=os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    ap.add_argument("--only", default="")
    ap.add_argument("--fixture", required=True, help="the m2d-errors-fixture executable")
    ap.add_argument("--skip-slow", action="store_true")
    ap.add_argument("--only-slow", action="store_true")
    ap.add_argument("--table", action="store_true")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = ap.parse_args()
    only = set(filter(None, args.only.split(",")))

    import cases  # noqa: F401  (registers CASES)
    if args.only_slow and os.environ.get("M2D_SANITIZED"):
        # The slow case is the 2-hour clip's memory bound; ASan's shadow memory and quarantine
        # make RSS meaningless, and the release stage runs it.
        print("bad-input matrix: the slow cases are not run under the sanitizers (M2D_SANITIZED)")
        return 77

    tmp = tempfile.mkdtemp(prefix="m2d-errors-")
    ctx = Ctx(os.path.abspath(args.bin), args.src, tmp, os.path.abspath(args.fixture))
    results, missing = [], set()
    failed = 0
    for c in CASES:
        if only and c.id not in only:
            continue
        if (c.slow and args.skip_slow) or (not c.slow and args.only_slow):
            continue
        if not os.path.exists(ctx.tool(c.tool)):
            missing.add(c.tool)
            results.append((c, None, "not run: m2d-%s is not built" % c.tool, None, 0, 0.0))
            continue
        ctx.case_id = c.id
        try:
            exps = c.fn(ctx)
        except Exception as e:  # a generator failing is the matrix's bug, but must not hide others
            failed += 1
            ctx.unmount_all()
            results.append((c, None, "FAILED to prepare: %r" % (e,), None, 0, 0.0))
            print("%-28s FAILED to prepare: %r" % (c.id, e), flush=True)
            continue
        if isinstance(exps, Expect):
            exps = [exps]
        all_problems, rc0, err0, rss0, sec0 = [], None, "", 0, 0.0
        try:
            for exp in exps:
                rc, err, rss_kb, sec = run_measured(exp)
                problems = check(c, exp, rc, err, rss_kb)
                if problems:
                    all_problems += problems
                    sys.stderr.write("---- %s: %s\n  argv: %s\n  stderr: %s\n" % (
                        c.id, "; ".join(problems), " ".join(exp.argv), err[-2000:]))
                if rc0 is None:
                    rc0, err0, rss0, sec0 = rc, err, rss_kb, sec
        finally:
            ctx.unmount_all()
        xfail = next((e.xfail for e in exps if e.xfail), None)
        if xfail and all_problems:
            status = "XFAIL (%s): %s" % (xfail, "; ".join(all_problems))
        elif xfail:
            status = "FAILED: XPASS: the known defect '%s' is fixed; remove the xfail marker" % xfail
            failed += 1
        else:
            status = "ok" if not all_problems else "FAILED: " + "; ".join(all_problems)
            failed += bool(all_problems)
        results.append((c, exps[0], status, rc0, rss0, sec0, err0) + ())
        print("%-28s %-6s %5.1fs %6.0f MB  %s" % (c.id, rc0, sec0, rss0 / 1024.0, status), flush=True)

    if args.table:
        print_table(results)
    if not args.keep:
        shutil.rmtree(tmp, ignore_errors=True)
    ran = sum(1 for r in results if r[2] == "ok" or r[2].startswith("FAILED") or r[2].startswith("XFAIL"))
    print("bad-input matrix: %d cases ran, %d failed, %d not run%s" % (
        ran, failed, len(results) - ran,
        (" (not built: %s)" % ", ".join("m2d-" + t for t in sorted(missing))) if missing else ""))
    if failed:
        return 1
    return 77 if missing else 0


def print_table(results):
    print("\n| case | input kind | tool | input | exit | message (first line) |")
    print("|---|---|---|---|---|---|")
    for r in results:
        c, exp, status = r[0], r[1], r[2]
        if exp is None:
            print("| %s | %s | m2d-%s | %s | | %s |" % (c.id, c.kind, c.tool, c.what, status))
            continue
        rc, err = r[3], r[6]
        if exp.rc == OK:
            msg = "(success%s)" % ("; " + exp.note if exp.note else "")
        else:
            # The line the case checks (a batch prints progress lines around it).
            lines = [ln.strip() for ln in err.splitlines() if ln.strip()]
            msg = next((ln for ln in lines if exp.msg and re.search(exp.msg[0], ln)), first_line(err))
            if exp.note:
                msg += "` (" + exp.note + ")`"
        msg = msg.replace("|", "\\|")
        # Temporary paths differ per run; show them as <tmp>.
        msg = re.sub(r"/tmp/m2d-errors-[^/]+/", "<tmp>/", msg)
        if status.startswith("XFAIL"):
            msg += "` **known defect**: " + exp.xfail + " `"
        print("| %s | %s | m2d-%s | %s | %s | `%s` |" % (c.id, c.kind, c.tool, c.what, rc, msg))


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    sys.modules.setdefault("bad_input_matrix", sys.modules[__name__])
    sys.exit(main())
