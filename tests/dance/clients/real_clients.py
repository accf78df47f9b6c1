#!/usr/bin/env python3
"""The motion outputs in the tools people open them with (ctest entries dance_client_*).

    real_clients.py CLIENT FIXTURE_EXE WORK_DIR   one client on a synthetic motion
    real_clients.py song BASE                     every client on m2d-infer's BASE.bvh, BASE.glb
                                                  against BASE.rig_joints.npy
    real_clients.py take FIXTURE_EXE WORK_DIR TAKE.bvh.gz SCALE
                                                  every client on a real motion-capture take put
                                                  through m2d's writers (bvh_to_motion_json.py)

CLIENT is one of blender-bvh, blender-glb, assimp, gltf-validator. FIXTURE_EXE
(tests/dance/write_motion_fixture.cpp) writes a synthetic 31-joint humanoid's motion through
m2d's BVH and GLB writers with m2d's forward kinematics beside it; 10 s at 30 fps, or 2 s when
M2D_SANITIZED=1. Exit 0: passed; 77: the client is not installed (skipped); else failed.
"""
import json
import os
import re
import shutil
import struct
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SKIP = 77


def run(cmd, timeout=120):
    # Blender's embedded Python finds its modules (numpy) through the first python3 on PATH;
    # a virtualenv's or pyenv's would hide Debian's.
    env = dict(os.environ, PATH=os.pathsep.join(d for d in os.environ.get("PATH", "").split(os.pathsep)
                                                 if not any(k in d for k in ("pyenv", "venv", "virtualenv"))))
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout, env=env)
    return p.returncode, p.stdout


def need(tool):
    if shutil.which(tool) is None:
        print("skipped: %s is not installed (scripts/install-deps.sh installs it)" % tool)
        sys.exit(SKIP)


def glb_parts(glb):
    data = open(glb, "rb").read()
    length = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + length]), data[20 + length + 8:]


def glb_joints(glb):
    return len(glb_parts(glb)[0]["skins"][0]["joints"])


def bvh_fps(bvh):
    return 1 / float(re.search(r"^Frame Time:\s*(\S+)", open(bvh).read(), re.M).group(1))


def blender(target, fk, fps):
    need("blender")
    rc, out = run(["blender", "-b", "--factory-startup", "--python-exit-code", "1",
                   "-P", os.path.join(HERE, "blender_check.py"), "--", target, fk, "%.9g" % fps])
    print(out)
    if rc != 0 or "blender_check: OK" not in out:
        sys.exit("Blender's importer disagrees with m2d on %s (exit %d)" % (target, rc))


def assimp(glb, bvh, joints):
    need("assimp")
    for target in (glb, bvh):
        rc, out = run(["assimp", "info", target])
        summary = "\n".join(l for l in out.splitlines() if not l.endswith("%"))
        print(summary)
        if rc != 0:
            sys.exit("assimp could not read %s (exit %d)" % (target, rc))
        field = lambda name: int(re.search(r"^%s:\s+(\d+)" % name, summary, re.M).group(1))
        # BVH End Sites become nodes of their own, so a BVH has more nodes than joints.
        if field("Animations") != 1 or field("Animation Channels") != joints or field("Nodes") < joints:
            sys.exit("assimp read %s with the wrong shape: %d animations, %d channels, %d nodes (expected 1, %d, >= %d)" %
                     (target, field("Animations"), field("Animation Channels"), field("Nodes"), joints, joints))
        if target == glb and (field("Bones") != joints or field("Meshes") != 1):
            sys.exit("assimp found %d bones and %d meshes in %s, expected %d and 1" %
                     (field("Bones"), field("Meshes"), target, joints))


def validator(glb):
    need("node")
    rc, out = run([os.path.join(HERE, "setup.sh")], timeout=300)
    if rc != 0:
        sys.exit("installing the glTF validator failed: %s" % out)
    rc, out = run(["node", os.path.join(HERE, "validate_gltf.js"), glb])
    print(out)
    if rc != 0:
        sys.exit("the Khronos glTF validator reports errors in %s" % glb)


def main():
    if sys.argv[1] == "song":
        base = sys.argv[2]
        bvh, glb, fk = base + ".bvh", base + ".glb", base + ".rig_joints.npy"
        fps = bvh_fps(bvh)
        blender(bvh, fk, fps)
        blender(glb, fk, fps)
        assimp(glb, bvh, glb_joints(glb))
        validator(glb)
        print("song %s: OK" % base)
        return
    client, fixture_exe, work = sys.argv[1:4]
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    frames = 60 if os.environ.get("M2D_SANITIZED") == "1" else 300
    if client == "take":
        take, scale = sys.argv[4], sys.argv[5]
        if not os.path.exists(take):
            print("skipped: %s is not in this checkout" % take)
            sys.exit(SKIP)
        # 120 fps takes at 30 fps: every 4th frame, from 2 s in.
        motion = os.path.join(work, "take.json")
        rc, out = run([sys.executable, os.path.join(HERE, "bvh_to_motion_json.py"), take, motion, "--scale", scale,
                       "--first", "240", "--frames", str(frames), "--step", "4"])
        if rc != 0:
            sys.exit("could not convert %s: %s" % (take, out))
        rc, out = run([fixture_exe, work, "--from", motion])
        if rc != 0:
            sys.exit("fixture writer failed on %s (%d): %s" % (take, rc, out))
        base = os.path.join(work, "motion")
        fps = bvh_fps(base + ".bvh")
        blender(base + ".bvh", base + ".joints.npy", fps)
        blender(base + ".glb", base + ".joints.npy", fps)
        assimp(base + ".glb", base + ".bvh", glb_joints(base + ".glb"))
        validator(base + ".glb")
        print("take %s: OK" % take)
        return
    rc, out = run([fixture_exe, work, str(frames), "30"])
    if rc != 0:
        sys.exit("fixture writer failed (%d): %s" % (rc, out))
    bvh, glb, fk = (os.path.join(work, f) for f in ("motion.bvh", "motion.glb", "motion.joints.npy"))
    if client == "blender-bvh":
        blender(bvh, fk, 30)
    elif client == "blender-glb":
        blender(glb, fk, 30)
    elif client == "assimp":
        assimp(glb, bvh, glb_joints(glb))
    elif client == "gltf-validator":
        validator(glb)
    else:
        sys.exit("unknown client %s" % client)
    print("%s: OK" % client)


if __name__ == "__main__":
    main()
