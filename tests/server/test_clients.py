"""m2d-server: every client call of docs/server.md (curl, Python requests, JavaScript fetch)
against a server with a token; then uploads as clients send them and every refusal with its
true cause; and no response carries a path of the server's machine.
Usage: test_clients.py BIN_DIR SOURCE_DIR [curl|python|js|refusals]..."""
import json, os, re, shutil, subprocess, sys, zlib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from harness import SANITIZED, Server, check, json_error, metric, no_paths, request, write_song  # noqa: E402

bin_dir, src = sys.argv[1:3]
parts = sys.argv[3:] or ["curl", "python", "js", "refusals"]
TOKEN = "test-token-0123456789abcdef"


def doc_blocks(lang):
    text = open(os.path.join(src, "docs", "server.md"), encoding="utf-8").read()
    blocks = re.findall(r"```%s m2d-client\n(.*?)```" % lang, text, re.S)
    check(blocks, "docs/server.md has no '%s m2d-client' block" % lang)
    return blocks


work = os.path.join(os.environ.get("TMPDIR", "/tmp"), "m2d_clients_%d" % os.getpid())
os.makedirs(work)
token_file = os.path.join(work, "tokens")
with open(token_file, "w") as f:
    f.write("# clients of the test\n%s\n" % TOKEN)
if SANITIZED:  # the 133 s clip takes too long under the sanitizers: a generated 10 s one
    write_song(os.path.join(work, "song.ogg"), seconds=10)
else:
    shutil.copy(os.path.join(src, "examples", "librosa_fishin.ogg"), os.path.join(work, "song.ogg"))
server = Server(bin_dir, src, "--token-file", token_file, "--max-body-mb", "2", "--workers", "2")
roots = [os.path.abspath(src), os.path.realpath(src), work, server.tmp, os.path.abspath(bin_dir)]
env = dict(os.environ, M2D=server.url, TOKEN=TOKEN)
try:
    if "curl" in parts:
        for line in doc_blocks("sh")[0].strip().splitlines():
            r = subprocess.run(line, shell=True, cwd=work, env=env, capture_output=True, timeout=300)
            check(r.returncode == 0, "docs call failed (%d): %s\n%s" % (r.returncode, line, r.stderr.decode()))
            no_paths(r.stdout.decode(errors="replace"), line, roots)
        for out in ("song.json", "song-form.json"):
            doc = json.load(open(os.path.join(work, out)))
            check(doc["format"] == "m2d-choreography" and doc["phrases"], out)
            check(doc["model"]["file"] == "demo.m2dw" and doc["model"]["checksum"].startswith("xxh64:"), doc["model"])
            check(doc["library"]["file"] == "demo_library", doc["library"])
            no_paths(open(os.path.join(work, out)).read(), out, roots)
        check(json.load(open(os.path.join(work, "song.json")))["song"] == "song", "?name= names the song")
        check(json.load(open(os.path.join(work, "song-form.json")))["song"] == "song", "the form's file name names the song")
        print("curl: %d documented calls work" % len(doc_blocks("sh")[0].strip().splitlines()))
    if "python" in parts:
        with open(os.path.join(work, "client.py"), "w") as f:
            f.write(doc_blocks("python")[0])
        r = subprocess.run([sys.executable, "client.py"], cwd=work, env=env, capture_output=True, timeout=300)
        check(r.returncode == 0, "the documented Python client failed:\n%s" % r.stderr.decode())
        check("phrases" in r.stdout.decode(), r.stdout.decode())
        print("python requests: " + r.stdout.decode().strip())
    if "js" in parts:
        node = shutil.which("node")
        if not node:
            print("js: node is not installed (scripts/install-deps.sh installs nodejs): not run")
            sys.exit(77)
        with open(os.path.join(work, "client.mjs"), "w") as f:
            f.write(doc_blocks("js")[0])
        r = subprocess.run([node, "client.mjs"], cwd=work, env=env, capture_output=True, timeout=300)
        check(r.returncode == 0, "the documented fetch client failed:\n%s" % r.stderr.decode())
        print("js fetch: " + r.stdout.decode().strip())
    if "refusals" in parts:
        auth = {"Authorization": "Bearer " + TOKEN}
        song = open(write_song(os.path.join(work, "short.wav"), seconds=4), "rb").read()
        seen = []

        def ask(method, path, body=b"", headers=None):
            h = dict(auth)
            h.update(headers or {})
            status, hdrs, out = request(server.port, method, path, body, h)
            check("x-request-id" in hdrs, "%s %s: no X-Request-Id" % (method, path))
            seen.append("%s %s -> %d %s %s" % (method, path, status, hdrs, out.decode(errors="replace")))
            return status, hdrs, out

        # The same bytes under every content type a client may send.
        for ctype in ("application/x-www-form-urlencoded", "application/octet-stream", "audio/wav", "text/plain", None):
            status, _, out = ask("POST", "/v1/choreography?name=t", song, {"Content-Type": ctype} if ctype else {})
            check(status == 200 and json.loads(out)["song"] == "t", "Content-Type %s: %d %r" % (ctype, status, out[:200]))
        # Chunked, and gzip-encoded.
        chunked = b"".join(b"%x\r\n%s\r\n" % (len(song[i:i + 30000]), song[i:i + 30000]) for i in range(0, len(song), 30000)) + b"0\r\n\r\n"
        status, _, out = ask("POST", "/v1/choreography", chunked, {"Transfer-Encoding": "chunked", "Content-Length": None})
        check(status == 200, "chunked upload: %d %r" % (status, out[:200]))
        status, _, out = ask("POST", "/v1/choreography", zlib.compress(song), {"Content-Encoding": "deflate"})
        check(status == 200, "deflate upload: %d %r" % (status, out[:200]))
        # The client's request id comes back.
        _, hdrs, _ = ask("GET", "/v1/info", headers={"X-Request-Id": "client-42"})
        check(hdrs["x-request-id"] == "client-42", hdrs)

        # Refusals, each with its true cause.
        big = b"\0" * (3 << 20)
        json_error(*ask("POST", "/v1/choreography", big)[::2], 413, "larger than --max-body-mb")
        json_error(*ask("POST", "/v1/choreography", big, {"Content-Type": "application/x-www-form-urlencoded"})[::2], 413, "--max-body-mb")
        big_chunked = b"".join(b"100000\r\n" + b"\0" * 0x100000 + b"\r\n" for _ in range(3)) + b"0\r\n\r\n"
        json_error(*ask("POST", "/v1/choreography", big_chunked, {"Transfer-Encoding": "chunked", "Content-Length": None})[::2], 413, "--max-body-mb")
        bomb = zlib.compress(b"\0" * (8 << 20))
        json_error(*ask("POST", "/v1/choreography", bomb, {"Content-Encoding": "deflate"})[::2], 413, "decoded")
        json_error(*ask("POST", "/v1/choreography", song, {"Content-Encoding": "zstd-x"})[::2], 415, "Content-Encoding")
        doc = json_error(*ask("POST", "/v1/choreography?name=junk.wav", b"RIFF\x10\0\0\0WAVEjunkjunkjunk")[::2], 400)
        check("junk.wav" in doc["error"] and doc["status"] == "bad_file", doc)
        json_error(*ask("POST", "/v1/choreography", b"")[::2], 400, "empty body")
        json_error(*ask("POST", "/v1/choreography", b"", {"Content-Length": None})[::2], 411, "Content-Length")
        form = (b"--XyZ\r\nContent-Disposition: form-data; name=\"comment\"\r\n\r\nhello\r\n--XyZ--\r\n")
        json_error(*ask("POST", "/v1/choreography", form, {"Content-Type": "multipart/form-data; boundary=XyZ"})[::2], 400, "no file field")
        json_error(*ask("POST", "/v1/choreography", b"--XyZ\r\ngarbage", {"Content-Type": "multipart/form-data; boundary=XyZ"})[::2], 400, "multipart")
        json_error(*ask("GET", "/v1/choreography")[::2], 405, "use POST")
        json_error(*ask("GET", "/v1/nothing")[::2], 404, "no such endpoint")
        json_error(*ask("POST", "/v1/choreography", b"x" * 10, {"Content-Length": "12x"})[::2], 400, "Content-Length")
        json_error(*ask("GET", "/" + "a" * 9000)[::2], 414)
        json_error(*ask("POST", "/v1/choreography", song, {"Authorization": "Bearer wrong-token-0123456789"})[::2], 401, "not valid")
        status, hdrs, _ = ask("GET", "/v1/info", headers={"Authorization": None})
        check(status == 401 and hdrs.get("www-authenticate", "").startswith("Bearer"), (status, hdrs))
        for s in seen:
            no_paths(s, s[:60], roots)
        m = server.metrics()
        check(metric(m, "m2d_http_requests_total", route="/v1/choreography", code="413") == 4, "413s in /metrics")
        print("refusals: %d requests, every status and cause as documented, no paths" % len(seen))
    for entry in server.access_log():
        no_paths(json.dumps(entry), "the access log", [work])
finally:
    code = server.stop()
    shutil.rmtree(work, ignore_errors=True)
check(code == 0, "m2d-server exited %s after SIGTERM" % code)
