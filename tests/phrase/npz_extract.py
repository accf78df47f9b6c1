#!/usr/bin/python3
"""Extracts arrays of a corpus fixture (.ref.npz) to .npy files for the C++ tests.

usage: npz_extract.py FIXTURE.npz OUT_DIR KEY [KEY ...]   (writes OUT_DIR/KEY.npy, float32 or int64)
"""
import os
import sys

import numpy as np

src, out = sys.argv[1], sys.argv[2]
os.makedirs(out, exist_ok=True)
with np.load(src) as z:
    for key in sys.argv[3:]:
        a = z[key]
        a = a.astype(np.int64) if a.dtype.kind in "iub" else a.astype(np.float32)
        np.save(os.path.join(out, key + ".npy"), np.ascontiguousarray(a))
