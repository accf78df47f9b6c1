# Runs inside Blender (blender -b --factory-startup --python-exit-code 1 -P blender_check.py --
# FILE FK_NPY FPS): imports m2d's BVH or GLB with Blender's own importer and checks the bone
# count, the frame count and every bone head's world position on sampled frames against m2d's
# forward kinematics FK_NPY ([frames, joints, 3], the skeleton's joint order: the joint names
# and their order come from the GLB's skin, or from a GLB beside the BVH, else from the BVH's
# hierarchy in file order). FPS is the motion's frame rate.
#
# Blender is Z up, m2d is Y up: both importers map m2d (x, y, z) to Blender (x, -z, y).
# Pose bone heads are compared in world space, so the glTF importer's bone orientation
# heuristics (which turn the bones, not their heads) do not matter.
import builtins
import json
import os
import re
import struct
import sys

import bpy
import numpy

# Debian's Blender 3.4: its BVH importer opens files with mode 'rU', which Python 3.11 refuses,
# and its glTF importer uses numpy.bool, which numpy 1.24 removed.
_open = builtins.open
def _open_without_u(file, mode="r", *args, **kwargs):
    return _open(file, mode.replace("U", ""), *args, **kwargs)
builtins.open = _open_without_u
if "bool" not in numpy.__dict__:
    numpy.bool = bool

path, fk_path, fps = sys.argv[sys.argv.index("--") + 1:][:3]
fps = float(fps)
fk = numpy.load(fk_path)
frames = fk.shape[0]


def glb_joint_names(glb):
    data = open(glb, "rb").read()
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    return [doc["nodes"][j]["name"] for j in doc["skins"][0]["joints"]]


beside = os.path.splitext(path)[0] + ".glb"
if os.path.exists(beside):
    names = glb_joint_names(beside)
else:
    names = re.findall(r"^\s*(?:ROOT|JOINT)\s+(\S+)", open(path).read(), re.M)
assert len(names) == fk.shape[1], "%d joints in %s, %d in %s" % (len(names), path, fk.shape[1], fk_path)

scene = bpy.context.scene
if path.endswith(".bvh"):
    bpy.ops.import_anim.bvh(filepath=path, global_scale=1.0, frame_start=1, use_fps_scale=False,
                            update_scene_fps=True, update_scene_duration=True, rotate_mode="NATIVE")
    first = 1
else:
    # The glTF importer keys at time x scene fps: at m2d's fps, key f lands on frame f.
    scene.render.fps, scene.render.fps_base = round(fps), round(fps) / fps
    bpy.ops.import_scene.gltf(filepath=path)
    first = None
arms = [o for o in scene.objects if o.type == "ARMATURE"]
assert len(arms) == 1, "expected one armature, found %d" % len(arms)
arm = arms[0]
bones = arm.pose.bones
assert len(bones) == len(names), "bone count %d, skeleton has %d joints" % (len(bones), len(names))
missing = [n for n in names if n not in bones]
assert not missing, "bones missing: %s" % missing

action = arm.animation_data.action
lo, hi = action.frame_range
if first is None:
    first = int(round(lo))
keys = sorted({round(k.co[0], 5) for fc in action.fcurves for k in fc.keyframe_points})
print("%s: %d bones, action frames %.3f..%.3f, %d distinct key times, scene fps %d" %
      (path, len(bones), lo, hi, len(keys), scene.render.fps))
assert len(keys) == frames, "frame count %d, m2d wrote %d" % (len(keys), frames)

step = max(1, frames // 12)
sample = sorted(set(list(range(0, frames, step)) + [frames - 1]))
worst = 0.0
for f in sample:
    # Key f's own frame (the glTF importer places keys at time x the scene's integer fps, so a
    # rate like 30.0012 puts them between frames).
    key = keys[f] if len(keys) == frames else first + f
    scene.frame_set(int(key), subframe=key - int(key))
    for j, n in enumerate(names):
        h = arm.matrix_world @ bones[n].head
        x, y, z = fk[f, j]
        d = max(abs(h.x - x), abs(h.y + z), abs(h.z - y))
        if d > worst:
            worst, where = d, (f, n, tuple(h), (x, -z, y))
print("worst world-position difference %.6f m over %d frames x %d joints at %s" % (worst, len(sample), len(names), where))
assert worst < 1e-3, "joint positions differ from m2d's forward kinematics by %.4f m (> 1 mm)" % worst
print("blender_check: OK")
