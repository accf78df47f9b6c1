"""m2d-server's /metrics and access control: /metrics parses as Prometheus text and counts
exactly what the test sent; a missing, malformed or wrong token gets 401 with no work done
(no song ran, per the metrics and the access log); --protect-ops closes the ops endpoints
too; binding beyond loopback without a token is refused.
Usage: test_metrics_auth.py BIN_DIR SOURCE_DIR"""
import atexit, os, shutil, subprocess, sys, tempfile, time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from harness import Server, check, json_error, metric, request, write_song  # noqa: E402

bin_dir, src = sys.argv[1:3]
tmp = tempfile.mkdtemp(prefix="m2d_auth_")
atexit.register(shutil.rmtree, tmp, True)
token = "s3cret-token-for-the-test-0001"
tokens = os.path.join(tmp, "tokens")
with open(tokens, "w") as f:
    f.write("old-token-still-accepted-0002\n%s\n" % token)
song = open(write_song(os.path.join(tmp, "song.wav"), seconds=4), "rb").read()
good = {"Authorization": "Bearer " + token}

server = Server(bin_dir, src, "--token-file", tokens)
try:
    m0 = server.metrics()
    bad = [{}, {"Authorization": "Basic dXNlcjpwYXNz"}, {"Authorization": "Bearer wrong"},
           {"Authorization": "Bearer " + token + "x"}, {"Authorization": "bearer " + token[:-1]}]
    for h in bad:
        status, hdrs, body = request(server.port, "POST", "/v1/choreography", song, h)
        json_error(status, body, 401)
        check(hdrs.get("www-authenticate", "").startswith("Bearer"), hdrs)
    m1 = server.metrics()
    check(metric(m1, "m2d_songs_total", outcome="ok") == metric(m1, "m2d_songs_total", outcome="error") == 0,
          "a song ran for an unauthorised request")
    check(metric(m1, "m2d_http_requests_total", route="/v1/choreography", code="401") == len(bad), "401s counted")
    check(not [e for e in server.access_log() if e.get("status") == 401 and e.get("bytes_out", 0) > 1000],
          "a 401 answer carried a body of work")
    # Authorised: the current token and the older one both work; the scheme is case-insensitive.
    for h in (good, {"Authorization": "Bearer old-token-still-accepted-0002"}, {"Authorization": "bearer " + token}):
        status, _, body = request(server.port, "POST", "/v1/choreography", song, h)
        check(status == 200, "authorised request: %d %r" % (status, body[:200]))
    json_error(*request(server.port, "POST", "/v1/choreography", b"not audio at all", good)[::2], 400)
    for _ in range(3):
        check(request(server.port, "GET", "/v1/health")[0] == 200, "health is open by default")
    check(request(server.port, "GET", "/v1/info")[0] == 401, "info needs the token")
    m2 = server.metrics()
    sent = {("/v1/choreography", "401"): 5, ("/v1/choreography", "200"): 3, ("/v1/choreography", "400"): 1,
            ("/v1/health", "200"): 3, ("/v1/info", "401"): 1, ("/metrics", "200"): 2}
    for (route, code), n in sent.items():
        got = metric(m2, "m2d_http_requests_total", route=route, code=code)
        check(got == n, "m2d_http_requests_total{route=%s,code=%s} = %s, the test sent %d" % (route, code, got, n))
    check(metric(m2, "m2d_songs_total", outcome="ok") == 3 and metric(m2, "m2d_songs_total", outcome="error") == 1, "songs")
    check(metric(m2, "m2d_http_request_duration_seconds_count", route="/v1/choreography") == 9, "latency histogram count")
    check(metric(m2, "m2d_http_received_bytes_total") >= 3 * len(song), "bytes in")
    check(metric(m2, "m2d_workers") == 2 and metric(m2, "m2d_ready") == 1, "gauges")
    print("metrics: parse strictly, count the %d requests sent; 401 x %d with no song run" % (sum(sent.values()), len(bad) + 1))
finally:
    code = server.stop()
check(code == 0, "exit %s" % code)

# --protect-ops: the token on health, ready and metrics too.
server = Server(bin_dir, src, "--token-file", tokens, "--protect-ops", wait_ready=False)
try:
    deadline = time.time() + 30
    while request(server.port, "GET", "/v1/ready", headers=good)[0] != 200:
        check(time.time() < deadline, "never ready")
        time.sleep(0.05)
    for path in ("/v1/health", "/v1/ready", "/metrics"):
        check(request(server.port, "GET", path)[0] == 401, path + " open with --protect-ops")
        check(request(server.port, "GET", path, headers=good)[0] == 200, path + " with the token")
    print("--protect-ops: health, ready, metrics need the token")
finally:
    server.stop()

# Beyond loopback: refused without a token (nothing is bound: the check comes first).
r = subprocess.run([os.path.join(bin_dir, "m2d-server"), "--model", os.path.join(src, "models", "demo.m2dw"),
                    "--library", os.path.join(src, "models", "demo_library"), "--host", "0.0.0.0"],
                   capture_output=True, timeout=30)
check(r.returncode == 2 and b"--insecure" in r.stderr and b"--token-file" in r.stderr, (r.returncode, r.stderr))
r = subprocess.run([os.path.join(bin_dir, "m2d-server"), "--model", "x", "--library", "y", "--token-file",
                    os.path.join(tmp, "missing")], capture_output=True, timeout=30)
check(r.returncode == 2 and b"missing" in r.stderr, (r.returncode, r.stderr))
with open(tokens, "w") as f:
    f.write("short\n")
r = subprocess.run([os.path.join(bin_dir, "m2d-server"), "--model", "x", "--library", "y", "--token-file", tokens],
                   capture_output=True, timeout=30)
check(r.returncode == 2 and b"16 characters" in r.stderr, (r.returncode, r.stderr))
print("--host 0.0.0.0 without a token: exit 2 naming --token-file and --insecure; bad token files named")

# A model that does not load: its exit code, its message, and no port file (nothing waits on one).
bad_model = os.path.join(tmp, "bad.m2dw")
with open(bad_model, "wb") as f:
    f.write(b"not a weight file")
port_file = os.path.join(tmp, "port")
r = subprocess.run([os.path.join(bin_dir, "m2d-server"), "--model", bad_model, "--library",
                    os.path.join(src, "models", "demo_library"), "--port", "0", "--port-file", port_file],
                   capture_output=True, timeout=30)
check(r.returncode == 3 and b"bad.m2dw" in r.stderr and not os.path.exists(port_file), (r.returncode, r.stderr))
print("a bad weight file: exit 3 naming it, no port file")
