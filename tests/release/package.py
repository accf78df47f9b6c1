#!/usr/bin/env python3
"""The Debian package works on its own: cpack builds it (as `make package` does) into a temporary
folder, dpkg-deb -x unpacks it, and from there m2d-infer --version and the main job run with the
packaged demo model and library (given, and found by default), m2d-server resolves libm2d.so to
the unpacked copy ($ORIGIN/../lib), and the packaged Python module imports and choreographs.

usage: package.py BUILD_DIR SOURCE_DIR VERSION
dpkg-shlibdeps (25 s: it only fills in the Depends field) is skipped here; make package runs it."""
import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile

build, src, version = sys.argv[1], sys.argv[2], sys.argv[3]
tmp = tempfile.mkdtemp(prefix="m2d-package-")
failures = []


def run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, **kw)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: rc {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    return r


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)


try:
    run(["cpack", "-G", "DEB", "-B", os.path.join(tmp, "deb"), "-D", "CPACK_DEBIAN_PACKAGE_SHLIBDEPS=OFF"], cwd=build)
    debs = glob.glob(os.path.join(tmp, "deb", "*.deb"))
    check(len(debs) == 1 and os.path.basename(debs[0]) == f"m2d_{version}_amd64.deb", f"packages: {debs}")
    info = run(["dpkg-deb", "-f", debs[0], "Package", "Version"]).stdout
    check(f"Version: {version}" in info and "Package: m2d" in info, f"control: {info}")
    root = os.path.join(tmp, "root")
    run(["dpkg-deb", "-x", debs[0], root])
    usr = os.path.join(root, "usr")
    for rel in ["bin/m2d-infer", "bin/m2d-analyze", "lib/libm2d.so", "lib/libm2d.a", "include/m2d.h",
                "lib/cmake/m2d/m2dConfig.cmake", "lib/pkgconfig/m2d.pc", "share/m2d/models/demo.m2dw",
                "share/m2d/models/demo_library/library.json", "share/doc/m2d/demo_library/LICENSE.md",
                "share/doc/m2d/CHANGELOG.md"]:
        check(os.path.exists(os.path.join(usr, rel)), f"the package lacks usr/{rel}")

    infer = os.path.join(usr, "bin", "m2d-infer")
    out = run([infer, "--version"]).stdout
    check(out.startswith(f"m2d-infer {version}\n"), f"--version: {out!r}")
    # The main job from the unpacked tree, in a folder that is neither the build nor the source.
    work = os.path.join(tmp, "work")
    os.makedirs(work)
    song = os.path.join(work, "librosa_fishin.ogg")
    shutil.copy(os.path.join(src, "examples", "librosa_fishin.ogg"), song)
    models = os.path.join(usr, "share", "m2d", "models")
    run([infer, "--model", os.path.join(models, "demo.m2dw"), "--library", os.path.join(models, "demo_library"),
         "--out-dir", os.path.join(work, "given"), song], cwd=work)
    given = json.load(open(os.path.join(work, "given", "librosa_fishin.json")))
    check(len(given["phrases"]) > 5 and given["model"]["file"] == "demo.m2dw", f"choreography: {given['model']}")
    run([infer, "--out-dir", os.path.join(work, "default"), song], cwd=work)  # the packaged defaults
    default = json.load(open(os.path.join(work, "default", "librosa_fishin.json")))
    check(default == given, "m2d-infer without --model/--library differs from the packaged model and library")

    server = os.path.join(usr, "bin", "m2d-server")
    if os.path.exists(server):
        ldd = run(["ldd", server]).stdout
        line = next((l for l in ldd.splitlines() if "libm2d.so" in l), "")
        check(os.path.join(usr, "lib") in os.path.realpath(line.split("=>")[1].split()[0]) if "=>" in line else False,
              f"m2d-server's libm2d.so: {line.strip()!r}")
        check(run([server, "--version"]).stdout.startswith(f"m2d-server {version}"), "m2d-server --version")

    modules = glob.glob(os.path.join(usr, "lib", "python3", "dist-packages", "m2d*.so"))
    if modules and not os.environ.get("M2D_SANITIZED"):
        code = ("import json, sys, m2d; c = m2d.Pipeline().choreograph(sys.argv[1]); "
                "print(m2d.__file__); print(c['model']['file'], len(c['phrases']))")
        r = run(["/usr/bin/python3", "-c", code, song], cwd=work,
                env=dict(os.environ, PYTHONPATH=os.path.dirname(modules[0])))
        lines = r.stdout.splitlines()
        check(lines[0].startswith(usr) and lines[1] == f"demo.m2dw {len(given['phrases'])}", f"python: {r.stdout!r}")
    else:
        print("the Python module is not in this build's package: its check not run")
    print(f"ok: {os.path.basename(debs[0])}, {len(given['phrases'])} phrases from the unpacked package")
finally:
    shutil.rmtree(tmp, ignore_errors=True)
sys.exit(1 if failures else 0)
