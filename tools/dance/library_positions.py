"""coco13 joint positions of a dance library's clips, version 1 or 2 (docs/dance_library.md), in
numpy: version 1 clips are stored as positions; version 2 clips (root translation + local
rotations) go through forward kinematics and the same convention as dance/skeleton_ops.cpp's
coco13_positions: pelvis at x = z = 0 per frame, y from the rest pelvis height, in rest body
heights."""
import json
import os

import numpy as np

COCO13 = ["head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
          "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle"]


def _qmul(a, b):
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz], -1)


def _qrot(q, v):
    u, w = q[..., :3], q[..., 3:]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def clip_positions(library_dir, doc, phrase):
    """[frames, 13, 3] float64 positions of one phrase entry of library.json `doc`."""
    if int(doc["version"]) < 2:
        return np.load(os.path.join(library_dir, phrase["clip"])).astype(float)
    sk = doc["skeleton"]
    names, parents, offsets = sk["joints"], sk["parents"], np.array(sk["offsets"], float)
    coco = [names.index(sk["coco13"][c]) for c in COCO13]
    root = np.load(os.path.join(library_dir, phrase["root"])).astype(float)
    rot = np.load(os.path.join(library_dir, phrase["rotations"])).astype(float)
    rot /= np.linalg.norm(rot, axis=2, keepdims=True)
    frames, joints = rot.shape[:2]
    pos, world = np.zeros((frames, joints, 3)), np.zeros((frames, joints, 4))
    rest = np.zeros((joints, 3))
    for j in range(joints):
        p = parents[j]
        if p < 0:
            world[:, j], pos[:, j] = rot[:, j], root
        else:
            world[:, j] = _qmul(world[:, p], rot[:, j])
            pos[:, j] = pos[:, p] + _qrot(world[:, p], np.broadcast_to(offsets[j], (frames, 3)))
            rest[j] = rest[p] + offsets[j]
    out = pos[:, coco]
    height = rest[coco[0], 1] - min(rest[coco[11], 1], rest[coco[12], 1])
    pelvis_rest = 0.5 * (rest[coco[7], 1] + rest[coco[8], 1]) - rest[:, 1].min()
    pelvis = 0.5 * (out[:, 7] + out[:, 8])
    out[:, :, 0] -= pelvis[:, None, 0]
    out[:, :, 2] -= pelvis[:, None, 2]
    out[:, :, 1] -= pelvis_rest
    return out / height


def library_clips(library_dir):
    """(phrase entries, [positions per phrase]) of a library folder."""
    with open(os.path.join(library_dir, "library.json")) as f:
        doc = json.load(f)
    return doc["phrases"], [clip_positions(library_dir, doc, p) for p in doc["phrases"]]
