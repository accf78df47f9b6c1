#!/usr/bin/env python3
"""Requests per second of m2d-server: starts SERVER (--port 0, --port-file) on MODEL and LIBRARY,
posts SONG to /v1/choreography from C client threads at once, REQUESTS requests per
concurrency level (after one warm-up request), and prints one line per level:
  concurrency C: N requests in W s = R requests/s (median latency L s), HTTP statuses {...}
Usage: server_load.py SERVER MODEL LIBRARY SONG [--concurrency 2,4] [--requests 12]
       [--workers 2] [--threads 1] [--label NAME] [--json OUT.json]
The server runs with OMP_WAIT_POLICY=passive, as its header recommends for servers."""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request


def post(url, body):
    req = urllib.request.Request(url, data=body, method="POST", headers={"Content-Type": "application/octet-stream"})
    t0 = time.monotonic()
    try:
        with urllib.request.urlopen(req, timeout=600) as r:
            r.read()
            status = r.status
    except urllib.error.HTTPError as e:
        status = e.code
    return status, time.monotonic() - t0


def level(url, body, concurrency, requests):
    todo = list(range(requests))
    lock = threading.Lock()
    results = []

    def client():
        while True:
            with lock:
                if not todo:
                    return
                todo.pop()
            r = post(url, body)
            with lock:
                results.append(r)

    t0 = time.monotonic()
    threads = [threading.Thread(target=client) for _ in range(concurrency)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.monotonic() - t0
    statuses = {}
    for s, _ in results:
        statuses[s] = statuses.get(s, 0) + 1
    ok = statuses.get(200, 0)
    return {"concurrency": concurrency, "requests": requests, "wall_s": wall, "requests_per_s": ok / wall,
            "median_latency_s": statistics.median(l for _, l in results), "statuses": statuses}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("server")
    ap.add_argument("model")
    ap.add_argument("library")
    ap.add_argument("song")
    ap.add_argument("--concurrency", default="2,4")
    ap.add_argument("--requests", type=int, default=12)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--label", default="m2d-server")
    ap.add_argument("--json")
    a = ap.parse_args()
    body = open(a.song, "rb").read()
    with tempfile.TemporaryDirectory() as tmp:
        port_file = os.path.join(tmp, "port")
        env = dict(os.environ, OMP_WAIT_POLICY="passive")
        proc = subprocess.Popen([a.server, "--model", a.model, "--library", a.library, "--port", "0", "--port-file",
                                 port_file, "--workers", str(a.workers), "--threads", str(a.threads),
                                 "--queue", "64"], env=env, stderr=subprocess.PIPE)
        try:
            deadline = time.monotonic() + 120
            while not (os.path.exists(port_file) and open(port_file).read().strip()):
                if proc.poll() is not None or time.monotonic() > deadline:
                    sys.exit(f"server_load: {a.server} did not start: {proc.stderr.read().decode(errors='replace')}")
                time.sleep(0.1)
            port = int(open(port_file).read().strip())
            url = f"http://127.0.0.1:{port}/v1/choreography?name=song"
            status, _ = post(url, body)  # warm-up: first-touch of the workspaces
            if status != 200:
                sys.exit(f"server_load: warm-up request got HTTP {status}")
            out = []
            for c in (int(x) for x in a.concurrency.split(",")):
                r = level(url, body, c, a.requests)
                r["label"] = a.label
                out.append(r)
                print(f"{a.label}: concurrency {c}: {r['requests']} requests in {r['wall_s']:.2f} s = "
                      f"{r['requests_per_s']:.3f} requests/s (median latency {r['median_latency_s']:.2f} s), "
                      f"HTTP statuses {r['statuses']}", flush=True)
            if a.json:
                json.dump(out, open(a.json, "w"), indent=1)
        finally:
            proc.terminate()
            proc.wait(timeout=30)


if __name__ == "__main__":
    main()
