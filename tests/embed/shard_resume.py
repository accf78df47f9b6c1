"""m2d-infer --manifest/--shard/--resume: shards partition the manifest, and a run killed by
SIGKILL after its first outputs, then resumed, ends with every song written exactly once.
Usage: shard_resume.py BIN_DIR SOURCE_DIR"""
import atexit, json, os, shutil, signal, subprocess, sys, tempfile, time

bin_dir, src = sys.argv[1:3]
infer = os.path.join(bin_dir, "m2d-infer")
tmp = tempfile.mkdtemp(prefix="m2d_shard_")
atexit.register(shutil.rmtree, tmp, True)
lib = os.path.join(src, "models", "demo_library")
k = len(json.load(open(os.path.join(lib, "library.json")))["phrases"])
model = os.path.join(tmp, "model.m2dw")
subprocess.run([sys.executable, os.path.join(src, "tools", "convert.py"), "--random", "3", "--config", "small",
                "--k", str(k), "--model-id", "shard", model], check=True, stdout=subprocess.DEVNULL)

# Six songs: one short bundled clip under six names (symlinks), so the test stays fast.
clip = os.path.join(src, "tests", "data", "corpus", "edge_hires_96k.flac")
os.makedirs(os.path.join(tmp, "songs"))
names = ["s%d" % i for i in range(6)]
for n in names:
    os.symlink(clip, os.path.join(tmp, "songs", n + ".flac"))
manifest = os.path.join(tmp, "manifest.txt")
with open(manifest, "w") as f:
    f.write("# a test manifest\n\n" + "".join("songs/%s.flac\n" % n for n in names))
base = [infer, "--model", model, "--library", lib, "--threads", "1", "--manifest", manifest]

# Partition: three shards into three folders; every song in exactly one, none twice.
seen = {}
for i in range(3):
    out = os.path.join(tmp, "shard%d" % i)
    env = dict(os.environ, JOB_COMPLETION_INDEX=str(i)) if i == 2 else None
    r = subprocess.run(base + ["--shard", "env/3" if i == 2 else "%d/3" % i, "--out-dir", out], env=env,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for f in os.listdir(out):
        assert f.endswith(".json"), f
        assert f not in seen, "%s in shards %d and %d" % (f, seen[f], i)
        seen[f] = i
assert sorted(seen) == sorted(n + ".json" for n in names), seen
assert [seen[n + ".json"] for n in names] == [0, 1, 2, 0, 1, 2], seen
bad = subprocess.run(base + ["--shard", "3/3"], capture_output=True, text=True)
assert bad.returncode != 0 and "index 3" in bad.stderr, bad.stderr

# Kill after the first output, then resume.
out = os.path.join(tmp, "killed")
p = subprocess.Popen(base + ["--out-dir", out], stderr=subprocess.DEVNULL)
deadline = time.time() + 120
while time.time() < deadline and not (os.path.isdir(out) and any(f.endswith(".json") for f in os.listdir(out))):
    time.sleep(0.02)
os.kill(p.pid, signal.SIGKILL)
p.wait()
done = {f: os.stat(os.path.join(out, f)).st_mtime_ns for f in os.listdir(out) if f.endswith(".json")}
assert 1 <= len(done) < len(names), "kill came too late to test resumption: %s" % sorted(done)
# A truncated output and a stale temp file, as a crash in the middle of a write could leave.
victim = [n for n in names if n + ".json" not in done][0]
with open(os.path.join(out, victim + ".json"), "w") as f:
    f.write('{"format": "m2d.choreography", "phr')
with open(os.path.join(out, names[-1] + ".json.tmp.12345.0"), "w") as f:
    f.write("{")
r = subprocess.run(base + ["--out-dir", out, "--resume"], capture_output=True, text=True)
assert r.returncode == 0, r.stderr
assert "%d of %d songs already done" % (len(done), len(names)) in r.stderr, r.stderr
after = sorted(os.listdir(out))
assert after == sorted(n + ".json" for n in names), after
for f, mtime in done.items():
    assert os.stat(os.path.join(out, f)).st_mtime_ns == mtime, f + " was redone"
for n in names:
    doc = json.load(open(os.path.join(out, n + ".json")))
    assert doc["phrases"], n
r = subprocess.run(base + ["--out-dir", out, "--resume"], capture_output=True, text=True)
assert r.returncode == 0 and "6 of 6 songs already done" in r.stderr, r.stderr
print("shards partition %d songs; killed after %d, resumed the other %d" % (len(names), len(done), len(names) - len(done)))
