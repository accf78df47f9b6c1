"""Shared pieces of the m2d-server tests (tests/server/test_*.py): start a server on loopback
with the bundled demo model, generate test audio, talk raw HTTP, parse /metrics strictly.
Nothing here reads outside the repository and the build tree."""
import atexit, json, math, os, re, shutil, signal, socket, struct, subprocess, sys, tempfile, time, wave

SANITIZED = bool(os.environ.get("M2D_SANITIZED"))


def fail(msg):
    print("FAIL: " + msg, file=sys.stderr)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)


def write_song(path, seconds=6.0, bpm=120.0, rate=22050):
    """A click track with a tone under it: a song the engine cuts into phrases, made here."""
    n = int(seconds * rate)
    period = int(rate * 60.0 / bpm)
    frames = bytearray()
    for i in range(n):
        v = 0.2 * math.sin(2 * math.pi * 220.0 * i / rate) + 0.1 * math.sin(2 * math.pi * 330.0 * i / rate)
        k = i % period
        if k < 400:
            v += 0.7 * math.exp(-k / 60.0) * (1 if (i // 7) % 2 else -1)
        frames += struct.pack("<h", max(-32767, min(32767, int(v * 32767))))
    with wave.open(path, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(bytes(frames))
    return path


class Server:
    """m2d-server on 127.0.0.1, a free port; stderr (the access log) goes to a file."""

    def __init__(self, bin_dir, src, *args, wait_ready=True):
        self.tmp = tempfile.mkdtemp(prefix="m2d_server_test_")
        atexit.register(shutil.rmtree, self.tmp, True)
        self.src = src
        self.port_file = os.path.join(self.tmp, "port")
        self.log_path = os.path.join(self.tmp, "stderr.log")
        self.log = open(self.log_path, "wb")
        cmd = [os.path.join(bin_dir, "m2d-server"), "--model", os.path.join(src, "models", "demo.m2dw"),
               "--library", os.path.join(src, "models", "demo_library"), "--port", "0",
               "--port-file", self.port_file, "--threads", "1"] + [str(a) for a in args]
        self.proc = subprocess.Popen(cmd, stderr=self.log, env=dict(os.environ, OMP_WAIT_POLICY="passive"))
        deadline = time.time() + 60
        while not (os.path.exists(self.port_file) and open(self.port_file).read().strip()):
            check(self.proc.poll() is None, "m2d-server exited with %s: %s" % (self.proc.returncode, self.stderr()))
            check(time.time() < deadline, "m2d-server did not start")
            time.sleep(0.02)
        self.port = int(open(self.port_file).read())
        self.url = "http://127.0.0.1:%d" % self.port
        if wait_ready:
            while True:
                status, _, _ = request(self.port, "GET", "/v1/ready")
                if status == 200:
                    break
                check(time.time() < deadline, "m2d-server never became ready")
                time.sleep(0.02)

    def stderr(self):
        self.log.flush()
        return open(self.log_path, encoding="utf-8", errors="replace").read()

    def access_log(self):
        out = []
        for line in self.stderr().splitlines():
            if line.startswith("{"):
                out.append(json.loads(line))
        return out

    def metrics(self, headers=None):
        status, _, body = request(self.port, "GET", "/metrics", headers=headers or {})
        check(status == 200, "/metrics answered %s" % status)
        return parse_prometheus(body.decode())

    def stop(self, sig=signal.SIGTERM, timeout=30):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                fail("m2d-server did not exit %d s after signal %d" % (timeout, sig))
        return self.proc.returncode


def request(port, method, path, body=b"", headers=None, timeout=60):
    """One HTTP/1.1 request on a fresh connection: (status, headers dict lower-cased, body)."""
    h = {"Host": "127.0.0.1:%d" % port, "Connection": "close"}
    if body or method == "POST":
        h["Content-Length"] = str(len(body))
    h.update(headers or {})
    h = {k: v for k, v in h.items() if v is not None}  # None drops a header
    head = "%s %s HTTP/1.1\r\n" % (method, path) + "".join("%s: %s\r\n" % kv for kv in h.items()) + "\r\n"
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        s.sendall(head.encode() + body)
        return read_response(s)


def read_response(s):
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = s.recv(65536)
        if not chunk:
            raise ConnectionError("connection closed before a response: %r" % data[:200])
        data += chunk
    head, rest = data.split(b"\r\n\r\n", 1)
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    headers = {}
    for line in lines[1:]:
        k, v = line.split(":", 1)
        headers[k.strip().lower()] = v.strip()
    n = int(headers.get("content-length", "0"))
    while len(rest) < n:
        chunk = s.recv(65536)
        if not chunk:
            break
        rest += chunk
    return status, headers, rest[:n]


def json_error(status, body, want_status, want_text=None):
    """An error answer: the status, a JSON body {error, status, request_id}, the cause named."""
    check(status == want_status, "status %s, expected %s: %r" % (status, want_status, body[:300]))
    doc = json.loads(body)
    check(set(doc) == {"error", "status", "request_id"}, "error body keys %s" % sorted(doc))
    if want_text:
        check(want_text in doc["error"], "error %r does not name %r" % (doc["error"], want_text))
    return doc


# --- Prometheus text format (0.0.4), strictly -------------------------------------------------

_NAME = r"[a-zA-Z_:][a-zA-Z0-9_:]*"
_LABEL = r'([a-zA-Z_][a-zA-Z0-9_]*)="((?:[^"\\\n]|\\["\\n])*)"'
_LABELS = r"\{(?:%s)(?:,%s)*\}" % (_LABEL.replace("(", "(?:").replace("(?:?:", "(?:"), _LABEL.replace("(", "(?:").replace("(?:?:", "(?:"))
_SAMPLE = re.compile(r"^(?P<name>%s)(?P<labels>%s)? (?P<value>\S+)(?: -?\d+)?$" % (_NAME, _LABELS))


def parse_prometheus(text):
    """{(name, frozenset(labels)): value}. Fails on anything the format does not allow: a
    sample before its TYPE, a TYPE twice, a bad name, label or value, a histogram whose
    buckets are not cumulative or lack +Inf / _count / _sum."""
    check(text.endswith("\n"), "metrics text does not end with a newline")
    types, samples = {}, {}
    for n, line in enumerate(text.split("\n")[:-1], 1):
        if line.startswith("# HELP "):
            check(re.match(r"^# HELP %s .*$" % _NAME, line), "line %d: bad HELP: %r" % (n, line))
            continue
        if line.startswith("# TYPE "):
            m = re.match(r"^# TYPE (%s) (counter|gauge|histogram|summary|untyped)$" % _NAME, line)
            check(m, "line %d: bad TYPE: %r" % (n, line))
            check(m.group(1) not in types, "line %d: TYPE %s given twice" % (n, m.group(1)))
            types[m.group(1)] = m.group(2)
            continue
        check(not line.startswith("#") and line.strip() == line and line, "line %d: not a sample: %r" % (n, line))
        m = _SAMPLE.match(line)
        check(m, "line %d: not a sample: %r" % (n, line))
        name, labels, value = m.group("name"), m.group("labels") or "", m.group("value")
        base = re.sub(r"_(bucket|sum|count)$", "", name)
        family = name if name in types else base
        check(family in types, "line %d: sample %s before its TYPE" % (n, name))
        if types[family] != "histogram":
            check(name == family, "line %d: %s is not a sample name of %s %s" % (n, name, types[family], family))
        lab = dict(re.findall(_LABEL, labels))
        try:
            v = float(value)
        except ValueError:
            fail("line %d: value %r is not a number" % (n, value))
        if types[family] == "counter":
            check(v >= 0, "line %d: negative counter" % n)
        key = (name, frozenset(lab.items()))
        check(key not in samples, "line %d: sample given twice: %r" % (n, line))
        samples[key] = v
    for family, t in types.items():
        if t != "histogram":
            continue
        series = {}
        for (name, lab), v in samples.items():
            if name == family + "_bucket":
                d = dict(lab)
                le = d.pop("le")
                series.setdefault(frozenset(d.items()), []).append((math.inf if le == "+Inf" else float(le), v))
        for lab, buckets in series.items():
            buckets.sort()
            check(buckets[-1][0] == math.inf, "%s%s: no +Inf bucket" % (family, dict(lab)))
            counts = [c for _, c in buckets]
            check(counts == sorted(counts), "%s%s: buckets not cumulative" % (family, dict(lab)))
            check(samples.get((family + "_count", lab)) == counts[-1], "%s%s: _count != +Inf bucket" % (family, dict(lab)))
            check((family + "_sum", lab) in samples, "%s%s: no _sum" % (family, dict(lab)))
    return samples


def metric(samples, name, **labels):
    return samples.get((name, frozenset(labels.items())), 0.0)


def no_paths(text, where, roots):
    """No filesystem path of this machine in a response."""
    for root in roots:
        if root and root in text:
            fail("%s carries a path of the server (%s): %r" % (where, root, text[:400]))
    for m in re.finditer(r"(?<![\w.:])/(?:home|root|tmp|work|usr|var|opt|etc|srv|mnt)/", text):
        fail("%s carries a path: %r" % (where, text[max(0, m.start() - 60):m.start() + 80]))
