"""m2d-server and slow or idle clients: 50 slow connections (headers and bodies trickling in)
do not delay a normal request beyond 2x its latency alone; each deadline answers 408 (or closes
an idle connection) on time; the connection cap answers 503 at once; keep-alive limits hold.
Usage: test_slow_clients.py BIN_DIR SOURCE_DIR"""
import json, os, socket, statistics, sys, threading, time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from harness import Server, check, json_error, metric, read_response, request, write_song  # noqa: E402

bin_dir, src = sys.argv[1:3]
SLOW = 50


def post_song(port, song):
    t0 = time.perf_counter()
    status, _, body = request(port, "POST", "/v1/choreography", song)
    check(status == 200, "normal request: %d %r" % (status, body[:200]))
    return time.perf_counter() - t0


def slow_clients(port, n, stop):
    """n connections: half send their headers a byte at a time, half their body; one byte per
    connection every 0.5 s, until `stop`."""
    socks = []
    for i in range(n):
        s = socket.create_connection(("127.0.0.1", port))
        if i % 2:
            s.sendall(b"POST /v1/choreography HTTP/1.1\r\nHost: x\r\nContent-Length: 1000000\r\n\r\nRIFF")
        else:
            s.sendall(b"POST /v1/choreography HTTP/1.1\r\nHost: x\r\nX-Slow: ")
        socks.append(s)
    def trickle():
        while not stop.is_set():
            for s in socks:
                try:
                    s.send(b"a")
                except OSError:
                    pass
            stop.wait(0.5)
        for s in socks:
            s.close()
    t = threading.Thread(target=trickle)
    t.start()
    return t


song_path = write_song(os.path.join(os.environ.get("TMPDIR", "/tmp"), "m2d_slow_%d.wav" % os.getpid()), seconds=20)
song = open(song_path, "rb").read()
os.remove(song_path)

# 1. Latency with 50 slow connections open, against the same request alone before and after.
server = Server(bin_dir, src, "--workers", "1", "--queue", "4", "--header-timeout", "120", "--body-timeout", "120")
try:
    post_song(server.port, song)  # warm-up
    # A hold-up by the slow clients shows in every attempt; a burst of other work on the machine
    # (the suite runs two tests at once, under the sanitizers too) in one at most: up to 3.
    for attempt in range(3):
        alone = [post_song(server.port, song) for _ in range(3)]
        stop = threading.Event()
        t = slow_clients(server.port, SLOW, stop)
        time.sleep(1.0)
        open_now = metric(server.metrics(), "m2d_connections_open")
        with_slow = [post_song(server.port, song) for _ in range(5)]
        open_after = metric(server.metrics(), "m2d_connections_open")
        stop.set()
        t.join()
        alone += [post_song(server.port, song) for _ in range(3)]
        check(open_now >= SLOW and open_after >= SLOW, "the slow connections were not all open (%s, %s)" % (open_now, open_after))
        a, w = statistics.median(alone), statistics.median(with_slow)
        print("attempt %d: latency alone %.3f s (median of %d), with %d slow connections open %.3f s (median of %d): %.2fx"
              % (attempt + 1, a, len(alone), SLOW, w, len(with_slow), w / a))
        if w <= 2 * a:
            break
        time.sleep(2.0)  # the slow connections' sockets close
    check(w <= 2 * a, "a normal request took %.3f s with %d slow connections open, %.3f s alone" % (w, SLOW, a))
finally:
    server.stop()

# 2. Each deadline, on time.
server = Server(bin_dir, src, "--header-timeout", "1", "--body-timeout", "1", "--body-min-rate", "1",
                "--idle-timeout", "1", "--keep-alive-max", "2", "--write-timeout", "2")
try:
    def timed(send):
        s = socket.create_connection(("127.0.0.1", server.port), timeout=10)
        t0 = time.perf_counter()
        s.sendall(send)
        try:
            r = read_response(s)
        except ConnectionError:
            r = None
        s.close()
        return r, time.perf_counter() - t0
    r, dt = timed(b"POST /v1/choreo")                                   # a stalled request line
    check(r is not None, "no answer to a stalled request line")
    json_error(r[0], r[2], 408, "--header-timeout")
    check(0.8 < dt < 5, "408 for the request line after %.2f s (--header-timeout 1)" % dt)
    r, dt = timed(b"POST /v1/choreography HTTP/1.1\r\nHost: x\r\nX-A: b")  # stalled headers
    json_error(r[0], r[2], 408, "--header-timeout")
    check(0.8 < dt < 5, "408 for the headers after %.2f s" % dt)
    r, dt = timed(b"POST /v1/choreography HTTP/1.1\r\nHost: x\r\nContent-Length: 100000\r\n\r\nRIFF")  # stalled body
    json_error(r[0], r[2], 408, "too slow")
    check(0.8 < dt < 5.5, "408 for the body after %.2f s (--body-timeout 1)" % dt)
    s = socket.create_connection(("127.0.0.1", server.port), timeout=10)  # idle: closed, no answer
    t0 = time.perf_counter()
    check(s.recv(100) == b"", "an idle connection got bytes")
    dt = time.perf_counter() - t0
    check(0.8 < dt < 5, "idle connection closed after %.2f s (--header-timeout 1)" % dt)
    s.close()
    # Keep-alive: two requests on one connection, the second says close (--keep-alive-max 2).
    s = socket.create_connection(("127.0.0.1", server.port), timeout=10)
    s.sendall(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n")
    st1, h1, _ = read_response(s)
    s.sendall(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n")
    st2, h2, _ = read_response(s)
    check(st1 == st2 == 200 and h1.get("connection") != "close" and h2.get("connection") == "close", (h1, h2))
    check(s.recv(10) == b"", "the connection stayed open after --keep-alive-max requests")
    s.close()
    print("deadlines: headers, body and idle cut at their limits; keep-alive max holds")
finally:
    server.stop()

# 3. The connection cap: the next connection is answered 503 at once, then served again.
server = Server(bin_dir, src, "--max-connections", "4", "--header-timeout", "60")
try:
    # The server must have taken all four before the fifth comes: each held connection is
    # answered once (kept alive), which proves it was accepted, however slow the machine is.
    # A connection closed just before (the harness's readiness probe) may still hold its slot
    # for a moment: a held connection refused then is retried, and the refusal counted.
    held, early_refusals = [], 0
    deadline = time.time() + 30
    while len(held) < 4:
        c = socket.create_connection(("127.0.0.1", server.port), timeout=30)
        c.sendall(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n")
        st, h, _ = read_response(c)
        if st == 503 and time.time() < deadline:
            c.close()
            early_refusals += 1
            time.sleep(0.1)
            continue
        check(st == 200 and h.get("connection") != "close", "held connection: %s %s" % (st, h))
        held.append(c)
    s = socket.create_connection(("127.0.0.1", server.port), timeout=5)
    t0 = time.perf_counter()
    st, h, body = read_response(s)
    s.close()
    json_error(st, body, 503, "--max-connections")
    check(time.perf_counter() - t0 < 1.0, "the refusal was not at once")
    for c in held:
        c.close()
    time.sleep(0.3)
    status, _, _ = request(server.port, "GET", "/v1/health")
    check(status == 200, "not served again after the held connections closed")
    check(metric(server.metrics(), "m2d_connections_refused_total") == 1 + early_refusals, "refusal not counted")
    print("cap: connection 5 of --max-connections 4 answered 503 at once")
finally:
    code = server.stop()
check(code == 0, "exit %s" % code)
