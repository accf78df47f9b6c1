"""Soak benchmark of m2d-server over loopback: SECONDS (default 300) at CONCURRENCY (4) clients
sending a mix of good songs, broken files, oversize uploads, slow uploads and bad tokens.
Fails (exit 1) on any 5xx other than 503 "busy", a dropped connection, a crash, or a resident
size after the run more than 10 % away from the one after the first minute (both sampled with
no request in flight). Prints p50/p99
latencies and requests per second. Stops by itself.
Usage: /usr/bin/python3 bench/server_soak.py [--bin build/bin] [--seconds 300] [--concurrency 4]"""
import argparse, collections, os, random, socket, sys, threading, time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "server"))
from harness import Server, request, read_response, write_song  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
ap.add_argument("--bin", default="build/bin")
ap.add_argument("--src", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
ap.add_argument("--seconds", type=float, default=300)
ap.add_argument("--concurrency", type=int, default=4)
ap.add_argument("--workers", type=int, default=2)
ap.add_argument("--seed", type=int, default=1)
args = ap.parse_args()

TOKEN = "soak-token-0123456789abcdef"
tmp = os.path.join(os.environ.get("TMPDIR", "/tmp"), "m2d_soak_%d" % os.getpid())
os.makedirs(tmp)
with open(os.path.join(tmp, "tokens"), "w") as f:
    f.write(TOKEN + "\n")
songs = [open(write_song(os.path.join(tmp, "s%d.wav" % i), seconds=s, bpm=b), "rb").read()
         for i, (s, b) in enumerate([(8, 120), (15, 96), (30, 132)])]
songs.append(open(os.path.join(args.src, "examples", "librosa_fishin.ogg"), "rb").read())
MAX_MB = 4
server = Server(args.bin, args.src, "--token-file", os.path.join(tmp, "tokens"), "--workers", args.workers,
                "--queue", 2, "--max-body-mb", MAX_MB, "--body-timeout", 2, "--body-min-rate", 64,
                "--header-timeout", 5, "--no-access-log")
auth = {"Authorization": "Bearer " + TOKEN}


def rss_kb(field="VmRSS:"):
    for line in open("/proc/%d/status" % server.proc.pid):
        if line.startswith(field):
            return int(line.split()[1])
    return 0


def broken(rng):
    s = bytearray(rng.choice(songs))
    kind = rng.randrange(3)
    if kind == 0:
        return bytes(rng.getrandbits(8) for _ in range(rng.randrange(10, 5000)))  # noise
    if kind == 1:
        return bytes(s[:rng.randrange(20, 200)])                               # truncated header
    for _ in range(50):                                                        # flipped bytes
        s[rng.randrange(len(s))] ^= 0xFF
    return bytes(s)


def slow_upload(rng):
    """Headers, then 1 KB every 0.25 s of a 200 KB body: below --body-min-rate, cut with 408."""
    body = rng.choice(songs)[:200000]
    s = socket.create_connection(("127.0.0.1", server.port), timeout=30)
    s.sendall(("POST /v1/choreography HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer %s\r\nContent-Length: %d\r\n\r\n"
               % (TOKEN, len(body))).encode())
    try:
        for i in range(0, len(body), 1024):
            s.sendall(body[i:i + 1024])
            time.sleep(0.25)
    except OSError:
        pass  # the server answered and closed: read its answer
    try:
        return read_response(s)[0]
    finally:
        s.close()


KINDS = [("good", 50), ("broken", 15), ("oversize", 10), ("slow", 10), ("bad_token", 15)]
EXPECT = {"good": {200, 503}, "broken": {200, 400, 415, 503}, "oversize": {413}, "slow": {408}, "bad_token": {401}}
results = collections.defaultdict(list)  # kind -> [(status, seconds)]
failures = []
lock = threading.Lock()
t_start = time.time()
stop_at = t_start + args.seconds
rss_first_minute = []


# At the first minute every client finishes its request and waits, so that the resident size
# is sampled at rest, as it is after the run: the two compare the same state.
pause = threading.Event()
resting = threading.Semaphore(0)


def client(i):
    rng = random.Random(args.seed * 1000 + i)
    population = [k for k, w in KINDS for _ in range(w)]
    while time.time() < stop_at:
        if pause.is_set():
            resting.release()
            while pause.is_set():
                time.sleep(0.01)
        kind = rng.choice(population)
        t0 = time.perf_counter()
        try:
            if kind == "good":
                status = request(server.port, "POST", "/v1/choreography?name=soak", rng.choice(songs), auth, timeout=300)[0]
            elif kind == "broken":
                status = request(server.port, "POST", "/v1/choreography?name=broken", broken(rng), auth, timeout=300)[0]
            elif kind == "oversize":
                status = request(server.port, "POST", "/v1/choreography", b"\0" * ((MAX_MB + 1) << 20), auth, timeout=300)[0]
            elif kind == "slow":
                status = slow_upload(rng)
            else:
                status = request(server.port, "POST", "/v1/choreography", rng.choice(songs),
                                 {"Authorization": "Bearer not-the-token"}, timeout=300)[0]
        except (OSError, ConnectionError) as e:
            status = "connection error: %s" % e
        dt = time.perf_counter() - t0
        with lock:
            results[kind].append((status, dt))
            if status not in EXPECT[kind]:
                failures.append((kind, status))


threads = [threading.Thread(target=client, args=(i,)) for i in range(args.concurrency)]
for t in threads:
    t.start()
minute = min(60.0, args.seconds / 5)
while any(t.is_alive() for t in threads):
    if not rss_first_minute and time.time() - t_start >= minute:
        pause.set()
        for _ in threads:
            resting.acquire()
        time.sleep(0.5)
        rss_first_minute.append(rss_kb())
        pause.clear()
    if server.proc.poll() is not None:
        failures.append(("server", "exited with %s" % server.proc.returncode))
        break
    time.sleep(0.2)
for t in threads:
    t.join()
wall = time.time() - t_start
time.sleep(0.5)
rss_end = rss_kb() if server.proc.poll() is None else 0
rss_peak = rss_kb("VmHWM:") if server.proc.poll() is None else 0
code = server.stop()


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))] if xs else float("nan")


total = sum(len(v) for v in results.values())
print("soak: %.0f s, concurrency %d, --workers %d, %d requests, %.2f req/s" % (wall, args.concurrency, args.workers, total, total / wall))
for kind, _ in KINDS:
    v = results[kind]
    codes = collections.Counter(s for s, _ in v)
    print("  %-9s %5d  p50 %.3f s  p99 %.3f s  statuses %s" % (kind, len(v), pct([d for _, d in v], 0.5),
                                                               pct([d for _, d in v], 0.99), dict(codes)))
ok = [d for s, d in results["good"] if s == 200]
print("  songs answered 200: %d, %.2f songs/s, latency p50 %.3f s p99 %.3f s" % (len(ok), len(ok) / wall, pct(ok, 0.5), pct(ok, 0.99)))
r0 = rss_first_minute[0] if rss_first_minute else 0
print("  RSS after %.0f s %.1f MB, after the run %.1f MB (%+.1f %%), peak %.1f MB; exit %s"
      % (minute, r0 / 1024, rss_end / 1024, 100.0 * (rss_end - r0) / max(r0, 1), rss_peak / 1024, code))
if not r0 or abs(rss_end - r0) > 0.10 * r0:
    failures.append(("rss", "%.1f MB after the first minute, %.1f MB after the run" % (r0 / 1024, rss_end / 1024)))
if code != 0:
    failures.append(("server", "exit %s" % code))
if failures:
    print("FAIL: %d unexpected outcomes, first: %s" % (len(failures), failures[:10]))
    sys.exit(1)
print("soak: no unexpected status, no dropped connection, no crash")
