"""m2d-server over loopback: a choreography for an upload, 4xx for bad input, 413 over the size
limit, health; then a bounded load test (REQUESTS uploads, CONCURRENCY at once) whose
throughput and latency percentiles are printed (docs/benchmarks.md).
Usage: server_load.py BIN_DIR SOURCE_DIR [REQUESTS CONCURRENCY]"""
import atexit, concurrent.futures, json, os, shutil, subprocess, sys, tempfile, time, urllib.error, urllib.request

bin_dir, src = sys.argv[1:3]
requests = int(sys.argv[3]) if len(sys.argv) > 3 else 8
concurrency = int(sys.argv[4]) if len(sys.argv) > 4 else 2
tmp = tempfile.mkdtemp(prefix="m2d_server_")
atexit.register(shutil.rmtree, tmp, True)
lib = os.path.join(src, "models", "demo_library")
k = len(json.load(open(os.path.join(lib, "library.json")))["phrases"])
model = os.path.join(tmp, "model.m2dw")
subprocess.run([sys.executable, os.path.join(src, "tools", "convert.py"), "--random", "3", "--config", "small",
                "--k", str(k), "--model-id", "server", model], check=True, stdout=subprocess.DEVNULL)
port_file = os.path.join(tmp, "port")
server = subprocess.Popen([os.path.join(bin_dir, "m2d-server"), "--model", model, "--library", lib, "--port", "0",
                           "--port-file", port_file, "--workers", "2", "--queue", "4", "--threads", "1",
                           "--max-body-mb", "4"], env=dict(os.environ, OMP_WAIT_POLICY="passive"))
try:
    deadline = time.time() + 60
    while not (os.path.exists(port_file) and open(port_file).read().strip()):
        assert server.poll() is None, "m2d-server exited with %s" % server.returncode
        assert time.time() < deadline, "m2d-server did not start"
        time.sleep(0.05)
    url = "http://127.0.0.1:%s" % open(port_file).read().strip()

    def post(body, name="song.flac"):
        req = urllib.request.Request(url + "/v1/choreography?name=" + name, data=body, method="POST",
                                     headers={"Content-Type": "application/octet-stream"})
        try:
            with urllib.request.urlopen(req, timeout=120) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as e:
            return e.code, json.loads(e.read() or b"{}")

    with urllib.request.urlopen(url + "/v1/health", timeout=10) as r:
        assert r.status == 200 and json.loads(r.read())["ok"] is True
    audio = open(os.path.join(src, "tests", "data", "corpus", "edge_hires_96k.flac"), "rb").read()
    status, doc = post(audio)
    assert status == 200, (status, doc)
    assert doc["format"] == "m2d-choreography" and doc["phrases"], doc
    status, doc = post(b"RIFF\x10\0\0\0WAVEjunkjunkjunk", "junk.wav")
    assert status == 400 and "junk.wav" in doc.get("error", ""), (status, doc)
    status, doc = post(b"", "empty.wav")
    assert 400 <= status < 500, (status, doc)
    status, _ = post(b"\0" * (5 << 20), "big.wav")
    assert status == 413, status

    latencies = []
    def one(_):
        t0 = time.perf_counter()
        s, d = post(audio)
        return s, time.perf_counter() - t0
    t0 = time.perf_counter()
    with concurrent.futures.ThreadPoolExecutor(concurrency) as ex:
        results = list(ex.map(one, range(requests)))
    wall = time.perf_counter() - t0
    codes = [s for s, _ in results]
    assert all(s in (200, 503) for s in codes), codes
    ok = sorted(t for s, t in results if s == 200)
    assert ok, codes
    pct = lambda q: ok[min(len(ok) - 1, int(round(q * (len(ok) - 1))))]
    print("load: %d requests, concurrency %d, %d ok, %d busy (503): %.2f req/s, latency p50 %.3f s p90 %.3f s p99 %.3f s"
          % (requests, concurrency, len(ok), codes.count(503), len(ok) / wall, pct(0.5), pct(0.9), pct(0.99)))
finally:
    server.terminate()
    server.wait(timeout=30)
