"""m2d-server shutdown: SIGTERM during a request lets it complete, refuses new connections,
closes idle kept-alive ones, and exits 0; SIGINT on an idle server exits 0 at once; a request
longer than --drain-seconds does not hold the exit past it.
Usage: test_drain.py BIN_DIR SOURCE_DIR"""
import os, signal, socket, sys, threading, time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from harness import Server, check, metric, read_response, request  # noqa: E402

bin_dir, src = sys.argv[1:3]
song = open(os.path.join(src, "examples", "librosa_fishin.ogg"), "rb").read()  # ~2 s of work


def in_flight(server):
    out = {}
    def run():
        try:
            out["answer"] = request(server.port, "POST", "/v1/choreography?name=inflight", song, timeout=120)
        except ConnectionError as e:  # case 3: the drain deadline cuts it
            out["error"] = e
    t = threading.Thread(target=run)
    t.start()
    deadline = time.time() + 30
    while metric(server.metrics(), "m2d_workers_busy") < 1:
        check(time.time() < deadline, "the request never reached a worker")
        time.sleep(0.02)
    return t, out


# 1. SIGTERM during a request.
server = Server(bin_dir, src, "--workers", "1", "--drain-seconds", "60")
idle = socket.create_connection(("127.0.0.1", server.port), timeout=10)
idle.sendall(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n")
check(read_response(idle)[0] == 200, "keep-alive connection")
t, out = in_flight(server)
t0 = time.perf_counter()
server.proc.send_signal(signal.SIGTERM)
refused = False
while time.perf_counter() - t0 < 5:
    try:
        socket.create_connection(("127.0.0.1", server.port), timeout=1).close()
    except (ConnectionRefusedError, ConnectionResetError):
        # A connect that reaches the accept queue in the instant the listener closes is
        # reset by the kernel instead of refused: either way the server did not take it.
        refused = True
        break
    time.sleep(0.05)
check(refused, "new connections were still accepted 5 s after SIGTERM")
check(idle.recv(10) == b"", "the idle kept-alive connection was not closed by the drain")
t.join()
status, headers, body = out["answer"]
check(status == 200 and b'"inflight"' in body, "the in-flight request got %s %r" % (status, body[:200]))
code = server.proc.wait(timeout=60)
check(code == 0, "exit %s after the drain" % code)
check(any(e.get("event") == "drain" for e in server.access_log()), "no drain event in the log")
print("SIGTERM: the in-flight request completed (200), new connections refused after %.2f s, exit 0"
      % (time.perf_counter() - t0))

# 2. SIGINT on an idle server.
server = Server(bin_dir, src)
t0 = time.perf_counter()
code = server.stop(signal.SIGINT, timeout=10)
check(code == 0, "exit %s after SIGINT" % code)
print("SIGINT: idle server exited 0 after %.2f s" % (time.perf_counter() - t0))

# 3. --drain-seconds bounds the drain.
server = Server(bin_dir, src, "--workers", "1", "--drain-seconds", "0.3")
t, out = in_flight(server)
t0 = time.perf_counter()
server.proc.send_signal(signal.SIGTERM)
code = server.proc.wait(timeout=30)
dt = time.perf_counter() - t0
t.join()
check("error" in out, "the request outlived the drain deadline: %s" % out)
check(code == 0 and dt < 1.5, "exit %s after %.2f s with --drain-seconds 0.3" % (code, dt))
check("--drain-seconds" in server.stderr(), "the abandoned drain is not logged")
print("--drain-seconds 0.3: exit 0 after %.2f s with a request still running" % dt)
