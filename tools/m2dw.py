#!/usr/bin/python3
"""Reader and writer of m2d weight files (.m2dw), in NumPy only.

A second, independent implementation of weights_format.md (the C++ one is nets/weight_file*.cpp):
tools/convert.py builds on it, and the tests check that each side reads what the other writes,
byte for byte. It writes the same canonical layout as the C++ writer (metadata in the order of
weights_format.md, then extra keys; tensors in docs/tensor_names.md order, then "transition"),
so `m2dw.py copy` of a C++-written file reproduces it exactly.

    /usr/bin/python3 tools/m2dw.py info FILE [--tensors]
    /usr/bin/python3 tools/m2dw.py verify FILE
    /usr/bin/python3 tools/m2dw.py copy IN OUT

XXH64 comes from libxxhash through ctypes when the library is there, else from the pure-Python
implementation below (slow: about 1 MB/s, fine for the small test models).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import struct
import sys
import tempfile
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

MAGIC = b"M2DW"
END_MAGIC = b"M2DW_END"
VERSION = 1
BYTE_ORDER = 0x01020304
HEADER_BYTES = 64
TRAILER_BYTES = 16
CHECKSUM_XXH64 = 1
ALIGN = 64
MAX_METADATA_COUNT = 1 << 16
MAX_TENSOR_COUNT = 1 << 16
MAX_KEY_BYTES = 256
MAX_NAME_BYTES = 1024
MAX_STRING_BYTES = 1 << 20
MAX_ARRAY_COUNT = 1 << 24
MAX_RANK = 8
TRANSITION = "transition"

# dtype codes of the tensor directory
F32, F16, BF16 = 0, 1, 2
DTYPE_NAMES = {F32: "f32", F16: "f16", BF16: "bf16"}
DTYPE_BYTES = {F32: 4, F16: 2, BF16: 2}
# metadata value types
T_I64, T_F64, T_BOOL, T_STRING, T_ARRAY = 0, 1, 2, 3, 4
TYPE_NAMES = {T_I64: "i64", T_F64: "f64", T_BOOL: "bool", T_STRING: "string", T_ARRAY: "array"}


class M2dwError(Exception):
    """A file that is not a valid .m2dw, or a model that cannot be written; the message starts
    with the file's path."""


# ---------------------------------------------------------------- XXH64 -----------------------
_P1, _P2, _P3, _P4, _P5 = (0x9E3779B185EBCA87, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9,
                           0x85EBCA77C2B2AE63, 0x27D4EB2F165667C5)
_M64 = (1 << 64) - 1


def _rotl(x: int, r: int) -> int:
    return ((x << r) | (x >> (64 - r))) & _M64


def _round(acc: int, lane: int) -> int:
    acc = (acc + lane * _P2) & _M64
    return (_rotl(acc, 31) * _P1) & _M64


def _merge(acc: int, val: int) -> int:
    acc ^= _round(0, val)
    return (acc * _P1 + _P4) & _M64


def xxh64_python(data: bytes, seed: int = 0) -> int:
    """XXH64 as in xxhash's spec (doc/xxhash_spec.md), for when libxxhash is absent."""
    n = len(data)
    p = 0
    if n >= 32:
        v1 = (seed + _P1 + _P2) & _M64
        v2 = (seed + _P2) & _M64
        v3 = seed & _M64
        v4 = (seed - _P1) & _M64
        stripes = np.frombuffer(data, dtype="<u8", count=(n // 32) * 4).tolist()
        for i in range(0, len(stripes), 4):
            v1 = _round(v1, stripes[i])
            v2 = _round(v2, stripes[i + 1])
            v3 = _round(v3, stripes[i + 2])
            v4 = _round(v4, stripes[i + 3])
        p = (n // 32) * 32
        h = (_rotl(v1, 1) + _rotl(v2, 7) + _rotl(v3, 12) + _rotl(v4, 18)) & _M64
        for v in (v1, v2, v3, v4):
            h = _merge(h, v)
    else:
        h = (seed + _P5) & _M64
    h = (h + n) & _M64
    while p + 8 <= n:
        k = struct.unpack_from("<Q", data, p)[0]
        h ^= _round(0, k)
        h = (_rotl(h, 27) * _P1 + _P4) & _M64
        p += 8
    if p + 4 <= n:
        k = struct.unpack_from("<I", data, p)[0]
        h ^= (k * _P1) & _M64
        h = (_rotl(h, 23) * _P2 + _P3) & _M64
        p += 4
    while p < n:
        h ^= (data[p] * _P5) & _M64
        h = (_rotl(h, 11) * _P1) & _M64
        p += 1
    h ^= h >> 33
    h = (h * _P2) & _M64
    h ^= h >> 29
    h = (h * _P3) & _M64
    h ^= h >> 32
    return h


def _load_libxxhash():
    for name in ("libxxhash.so.0", ctypes.util.find_library("xxhash")):
        if not name:
            continue
        try:
            lib = ctypes.CDLL(name)
            lib.XXH64.restype = ctypes.c_uint64
            lib.XXH64.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint64]
            return lib
        except OSError:
            continue
    return None


_LIBXXHASH = _load_libxxhash()


def xxh64(data, seed: int = 0) -> int:
    """XXH64 of a bytes-like object (bytes, bytearray, memoryview, contiguous ndarray)."""
    if _LIBXXHASH is None or os.environ.get("M2DW_PURE_PYTHON_XXH64"):
        return xxh64_python(bytes(data), seed)
    buf = np.frombuffer(data, dtype=np.uint8)
    return int(_LIBXXHASH.XXH64(buf.ctypes.data if buf.size else None, buf.size, seed))


# ---------------------------------------------------------------- fp16 / bf16 -----------------
def f32_to_bf16_bits(x: np.ndarray) -> np.ndarray:
    """Round to nearest even; NaN stays a (quiet) NaN. Same bits as f32_to_bf16() in C++."""
    u = np.ascontiguousarray(x, dtype=np.float32).view(np.uint32)
    nan = (u & 0x7FFFFFFF) > 0x7F800000
    r = ((u + (0x7FFF + ((u >> 16) & 1))) >> 16).astype(np.uint16)
    return np.where(nan, ((u >> 16) | 0x40).astype(np.uint16), r)


def bf16_bits_to_f32(h: np.ndarray) -> np.ndarray:
    return (np.asarray(h, dtype=np.uint16).astype(np.uint32) << 16).view(np.float32)


def encode(x: np.ndarray, dtype: int) -> bytes:
    x = np.ascontiguousarray(x, dtype=np.float32)
    if dtype == F32:
        return x.astype("<f4").tobytes()
    if dtype == F16:
        return x.astype("<f2").tobytes()  # numpy rounds to nearest even, overflow to inf
    return f32_to_bf16_bits(x).astype("<u2").tobytes()


def decode(raw: bytes, dtype: int, shape: Sequence[int]) -> np.ndarray:
    if dtype == F32:
        a = np.frombuffer(raw, dtype="<f4")
    elif dtype == F16:
        a = np.frombuffer(raw, dtype="<f2").astype(np.float32)
    else:
        a = bf16_bits_to_f32(np.frombuffer(raw, dtype="<u2"))
    return a.astype(np.float32).reshape(tuple(shape))


# ---------------------------------------------------------------- configuration ---------------
# ArchConfig / M2DConfig field names, defaults = the paper configuration.
PAPER_ARCH = {
    "base_width": 64, "blocks": [3, 4, 6, 3], "expansion": 4, "embed_dim": 512,
    "predictor_hidden": 1024, "se_width": 16, "resatt_blocks": 3, "resatt_shortcut": True,
    "num_classes": 1101, "has_decoder_mel": True, "has_decoder_melody": True,
    "has_decoder_rhythm": True, "input_frames": 128, "input_bands": 128,
}


def small_arch(k: int = 16) -> dict:
    """small_model_config() of nets/model_config.cpp."""
    a = dict(PAPER_ARCH)
    a.update(base_width=8, blocks=[1, 1, 1, 1], expansion=4, embed_dim=64, predictor_hidden=128,
             se_width=8, resatt_blocks=3, num_classes=k)
    return a


# Every key of the settings (non-arch) part of the metadata, in the writer's order: (key, type, default).
SETTINGS_KEYS: List[Tuple[str, int, object]] = [
    ("m2d.frontend.sample_rate", T_I64, 22050),
    ("m2d.frontend.n_fft", T_I64, 2048),
    ("m2d.frontend.hop_length", T_I64, 512),
    ("m2d.frontend.n_mels", T_I64, 128),
    ("m2d.frontend.fmin", T_F64, 0.0),
    ("m2d.frontend.fmax", T_F64, 0.0),
    ("m2d.frontend.power", T_F64, 2.0),
    ("m2d.frontend.center", T_BOOL, True),
    ("m2d.frontend.mel_scale", T_STRING, "slaney"),
    ("m2d.frontend.mel_norm", T_STRING, "slaney"),
    ("m2d.frontend.amin", T_F64, 1e-10),
    ("m2d.frontend.top_db", T_F64, 80.0),
    ("m2d.frontend.db_ref", T_STRING, "max"),
    ("m2d.input.norm_offset", T_F64, -40.0),
    ("m2d.input.norm_scale", T_F64, 40.0),
    ("m2d.input.time_resize", T_STRING, "linear_half_pixel"),
    ("m2d.model.id", T_STRING, "unnamed"),
]
# Optional arrays of K entries, written only when present.
DANCE_KEYS: List[Tuple[str, int]] = [
    ("m2d.model.dance_ids", T_STRING),
    ("m2d.model.dance_names", T_STRING),
    ("m2d.model.dance_beats", T_I64),
]
ARCH_KEYS = ["m2d.arch.base_width", "m2d.arch.blocks", "m2d.arch.expansion", "m2d.arch.embed_dim",
             "m2d.arch.predictor_hidden", "m2d.arch.se_width", "m2d.arch.resatt_blocks",
             "m2d.arch.resatt_shortcut", "m2d.arch.num_classes", "m2d.arch.decoders",
             "m2d.arch.input_frames", "m2d.arch.input_bands"]
KNOWN_KEYS = set(ARCH_KEYS) | {k for k, _, _ in SETTINGS_KEYS} | {k for k, _ in DANCE_KEYS}


def arch_metadata(a: dict) -> List[Tuple[str, int, object]]:
    decoders = (1 if a["has_decoder_mel"] else 0) | (2 if a["has_decoder_melody"] else 0) | \
        (4 if a["has_decoder_rhythm"] else 0)
    return [
        ("m2d.arch.base_width", T_I64, int(a["base_width"])),
        ("m2d.arch.blocks", T_ARRAY, (T_I64, [int(b) for b in a["blocks"]])),
        ("m2d.arch.expansion", T_I64, int(a["expansion"])),
        ("m2d.arch.embed_dim", T_I64, int(a["embed_dim"])),
        ("m2d.arch.predictor_hidden", T_I64, int(a["predictor_hidden"])),
        ("m2d.arch.se_width", T_I64, int(a["se_width"])),
        ("m2d.arch.resatt_blocks", T_I64, int(a["resatt_blocks"])),
        ("m2d.arch.resatt_shortcut", T_BOOL, bool(a["resatt_shortcut"])),
        ("m2d.arch.num_classes", T_I64, int(a["num_classes"])),
        ("m2d.arch.decoders", T_I64, decoders),
        ("m2d.arch.input_frames", T_I64, int(a["input_frames"])),
        ("m2d.arch.input_bands", T_I64, int(a["input_bands"])),
    ]


def arch_from_metadata(meta: Dict[str, Tuple[int, object]], where: str) -> dict:
    def get(key, typ):
        if key not in meta:
            raise M2dwError(f"{where}: metadata key '{key}' is missing (every m2d.arch.* key is required)")
        t, v = meta[key]
        if t != typ:
            raise M2dwError(f"{where}: metadata key '{key}' is {TYPE_NAMES.get(t, t)}, expected {TYPE_NAMES[typ]}")
        return v
    blocks_t, blocks = meta.get("m2d.arch.blocks", (None, None))
    if blocks_t != T_ARRAY or blocks[0] != T_I64 or len(blocks[1]) != 4:
        raise M2dwError(f"{where}: metadata key 'm2d.arch.blocks' must be an array of 4 i64")
    decoders = get("m2d.arch.decoders", T_I64)
    if not 0 <= decoders <= 7:
        raise M2dwError(f"{where}: m2d.arch.decoders = {decoders} has bits other than 1, 2, 4")
    return {
        "base_width": get("m2d.arch.base_width", T_I64), "blocks": list(blocks[1]),
        "expansion": get("m2d.arch.expansion", T_I64), "embed_dim": get("m2d.arch.embed_dim", T_I64),
        "predictor_hidden": get("m2d.arch.predictor_hidden", T_I64),
        "se_width": get("m2d.arch.se_width", T_I64), "resatt_blocks": get("m2d.arch.resatt_blocks", T_I64),
        "resatt_shortcut": get("m2d.arch.resatt_shortcut", T_BOOL),
        "num_classes": get("m2d.arch.num_classes", T_I64),
        "has_decoder_mel": bool(decoders & 1), "has_decoder_melody": bool(decoders & 2),
        "has_decoder_rhythm": bool(decoders & 4),
        "input_frames": get("m2d.arch.input_frames", T_I64), "input_bands": get("m2d.arch.input_bands", T_I64),
    }


def check_arch(a: dict, where: str) -> None:
    """The ranges nets/weight_file_config.cpp enforces on the architecture."""
    def rng(key, lo, hi):
        v = a[key]
        if not lo <= v <= hi:
            raise M2dwError(f"{where}: m2d.arch.{key} = {v} is not within [{lo}, {hi}]")
    rng("base_width", 1, 4096)
    if any(not 1 <= b <= 64 for b in a["blocks"]):
        raise M2dwError(f"{where}: m2d.arch.blocks = {a['blocks']} has an entry outside [1, 64]")
    rng("expansion", 1, 64)
    rng("embed_dim", 1, 1 << 16)
    if (a["has_decoder_melody"] or a["has_decoder_rhythm"]) and a["embed_dim"] % 16:
        raise M2dwError(f"{where}: m2d.arch.embed_dim = {a['embed_dim']} is not a multiple of 16")
    if a["has_decoder_mel"] and a["embed_dim"] % 8:
        raise M2dwError(f"{where}: m2d.arch.embed_dim = {a['embed_dim']} is not a multiple of 8")
    rng("predictor_hidden", 1, 1 << 16)
    rng("se_width", 1, 1 << 16)
    rng("resatt_blocks", 0, 64)
    rng("num_classes", 1, 1 << 20)
    if a["input_frames"] != 128 or a["input_bands"] != 128:
        raise M2dwError(f"{where}: input {a['input_frames']} x {a['input_bands']}; version 1 supports only 128 x 128")


def expected_tensors(a: dict) -> List[Tuple[str, Tuple[int, ...]]]:
    """docs/tensor_names.md, in canonical order (the same list as expected_tensors() in C++)."""
    b, e, E, H, S, K = (a["base_width"], a["expansion"], a["embed_dim"], a["predictor_hidden"],
                        a["se_width"], a["num_classes"])
    out: List[Tuple[str, Tuple[int, ...]]] = []

    def bn(p, c):
        for s in ("weight", "bias", "running_mean", "running_var"):
            out.append((f"{p}.{s}", (c,)))
    out.append(("encoder.conv1.weight", (b, 1, 7, 7)))
    bn("encoder.bn1", b)
    c_in = b
    for s in range(4):
        p = b << s
        for i in range(a["blocks"][s]):
            q = f"encoder.stages.{s}.{i}."
            out.append((q + "conv1.weight", (p, c_in, 1, 1)))
            bn(q + "bn1", p)
            out.append((q + "conv2.weight", (p, p, 3, 3)))
            bn(q + "bn2", p)
            out.append((q + "conv3.weight", (p * e, p, 1, 1)))
            bn(q + "bn3", p * e)
            if i == 0:
                out.append((q + "downsample.0.weight", (p * e, c_in, 1, 1)))
                bn(q + "downsample.1", p * e)
            c_in = p * e
    out.append(("encoder.conv6.weight", (E, b * 8 * e, 1, 1)))
    out.append(("encoder.conv6.bias", (E,)))
    if a["has_decoder_mel"]:
        chans = [E, E, E // 2, E // 2, E // 4, E // 4, E // 8, 1]
        kernels = [4, 4, 4, 4, 3, 4, 3, 4]
        ci = E
        for j in range(8):
            out.append((f"decoder_mel.deconvs.{j}.weight", (ci, chans[j], kernels[j], kernels[j])))
            ci = chans[j]
        out.append(("decoder_mel.deconvs.7.bias", (1,)))
        for j in range(7):
            bn(f"decoder_mel.bns.{j}", chans[j])
    for flag, net in (("has_decoder_melody", "decoder_melody"), ("has_decoder_rhythm", "decoder_rhythm")):
        if a[flag]:
            ci = E
            for j in range(5):
                co = E >> j
                out.append((f"{net}.deconvs.{j}.weight", (ci, co, 2)))
                out.append((f"{net}.deconvs.{j}.bias", (co,)))
                ci = co
            out.append((f"{net}.out.weight", (1, ci, 1)))
            out.append((f"{net}.out.bias", (1,)))
    out.append(("predictor.input.weight", (E, E)))
    out.append(("predictor.input.bias", (E,)))
    for r in range(a["resatt_blocks"]):
        q = f"predictor.blocks.{r}."
        out += [(q + "fc1.weight", (H, E)), (q + "fc1.bias", (H,))]
        bn(q + "bn1", H)
        out += [(q + "fc2.weight", (E, H)), (q + "fc2.bias", (E,))]
        bn(q + "bn2", E)
        out += [(q + "se_down.weight", (S, E)), (q + "se_down.bias", (S,)),
                (q + "se_up.weight", (E, S)), (q + "se_up.bias", (E,))]
    out.append(("predictor.output.weight", (K, E)))
    out.append(("predictor.output.bias", (K,)))
    return out


NETWORKS = ("encoder", "decoder_mel", "decoder_melody", "decoder_rhythm", "predictor")


def parameter_count(a: dict, network: str) -> int:
    """Trainable parameters (BN running statistics excluded), as parameter_count() in C++."""
    if network not in NETWORKS:
        raise ValueError(f"unknown network '{network}'")
    return sum(int(np.prod(shape)) for name, shape in expected_tensors(a)
               if name.startswith(network + ".") and not name.endswith((".running_mean", ".running_var")))


def check_transition(m: np.ndarray, k: int, where: str) -> None:
    if m.shape != (k, k):
        raise M2dwError(f"{where}: tensor 'transition': shape {list(m.shape)}, expected [{k},{k}]")
    if not np.all(np.isfinite(m)) or np.any(m < 0):
        raise M2dwError(f"{where}: tensor 'transition' has a value that is not a finite probability >= 0")
    sums = m.astype(np.float64).sum(axis=1)
    bad = np.nonzero(np.abs(sums - 1.0) > 1e-3)[0]
    if bad.size:
        raise M2dwError(f"{where}: tensor 'transition': row {bad[0]} sums to {sums[bad[0]]}, expected 1 within 1e-3")


# ---------------------------------------------------------------- the file ----------------------
class Model:
    """A weight file's content: `arch` (ArchConfig field names), `metadata` (every non-arch key:
    key -> (type, value), arrays as (T_ARRAY, (elem_type, list))), `tensors` (name -> float32
    ndarray) and `dtypes` (name -> storage dtype code; F32 when absent)."""

    def __init__(self, arch: dict, metadata: Optional[Dict[str, Tuple[int, object]]] = None,
                 tensors: Optional[Dict[str, np.ndarray]] = None, dtypes: Optional[Dict[str, int]] = None):
        self.arch = dict(arch)
        self.metadata = dict(metadata or {})
        self.tensors = dict(tensors or {})
        self.dtypes = dict(dtypes or {})

    def setting(self, key: str):
        for k, _, default in SETTINGS_KEYS:
            if k == key:
                return self.metadata.get(key, (None, default))[1]
        raise KeyError(key)

    def metadata_entries(self) -> List[Tuple[str, int, object]]:
        """The metadata as written: arch keys, settings (defaults filled in), dance arrays, extras."""
        out = arch_metadata(self.arch)
        for key, typ, default in SETTINGS_KEYS:
            t, v = self.metadata.get(key, (typ, default))
            if typ == T_F64 and t == T_I64:
                t, v = T_F64, float(v)
            if t != typ:
                raise M2dwError(f"metadata key '{key}' is {TYPE_NAMES.get(t, t)}, expected {TYPE_NAMES[typ]}")
            if typ == T_F64:
                v = float(np.float32(v))  # ModelConfig holds float: what the C++ writer would store
            if typ == T_I64:
                v = int(v)
            out.append((key, typ, v))
        for key, elem in DANCE_KEYS:
            if key in self.metadata:
                t, v = self.metadata[key]
                if t != T_ARRAY or v[0] != elem:
                    raise M2dwError(f"metadata key '{key}' must be an array of {TYPE_NAMES[elem]}")
                if v[1]:
                    out.append((key, T_ARRAY, (elem, list(v[1]))))
        for key, (t, v) in self.metadata.items():
            if key not in KNOWN_KEYS:
                out.append((key, t, v))
        return out


def _pack_string(s) -> bytes:
    b = s.encode("utf-8", errors="surrogateescape") if isinstance(s, str) else bytes(s)
    return struct.pack("<Q", len(b)) + b


def _pack_value(t: int, v) -> bytes:
    if t == T_I64:
        return struct.pack("<q", int(v))
    if t == T_F64:
        return struct.pack("<d", float(v))
    if t == T_BOOL:
        return struct.pack("<B", 1 if v else 0)
    if t == T_STRING:
        return _pack_string(v)
    if t == T_ARRAY:
        elem, items = v
        if elem == T_ARRAY:
            raise M2dwError("arrays of arrays are not stored")
        return struct.pack("<IQ", elem, len(items)) + b"".join(_pack_value(elem, x) for x in items)
    raise M2dwError(f"unknown metadata type {t}")


def _align(x: int) -> int:
    return (x + ALIGN - 1) // ALIGN * ALIGN


def serialize(model: Model, where: str = "m2dw") -> bytes:
    """The file's bytes: validates the model first (M2dwError names the tensor)."""
    a = model.arch
    check_arch(a, where)
    k = a["num_classes"]
    for key, _ in DANCE_KEYS:
        if key in model.metadata:
            n = len(model.metadata[key][1][1])
            if n not in (0, k):
                raise M2dwError(f"{where}: {key} has {n} entries, expected m2d.arch.num_classes = {k}")
    expected = expected_tensors(a)
    order = []
    for name, shape in expected:
        if name not in model.tensors:
            raise M2dwError(f"{where}: tensor '{name}' is missing (expected shape {list(shape)} from m2d.arch.*)")
        t = np.asarray(model.tensors[name])
        if tuple(t.shape) != tuple(shape):
            raise M2dwError(f"{where}: tensor '{name}': shape {list(t.shape)}, expected {list(shape)} from m2d.arch.*")
        order.append(name)
    if TRANSITION in model.tensors:
        check_transition(np.asarray(model.tensors[TRANSITION], dtype=np.float32), k, where)
        if model.dtypes.get(TRANSITION, F32) != F32:
            raise M2dwError(f"{where}: tensor 'transition' must be stored as f32")
        order.append(TRANSITION)
    unknown = sorted(set(model.tensors) - set(order))
    if unknown:
        raise M2dwError(f"{where}: tensor '{unknown[0]}' is not a tensor of the model m2d.arch.* describes "
                        f"({len(unknown)} such; see docs/tensor_names.md)")

    meta = b"".join(_pack_string(key) + struct.pack("<I", t) + _pack_value(t, v)
                    for key, t, v in model.metadata_entries())
    n_meta = len(model.metadata_entries())
    blobs, directory, offset = [], [], 0
    for name in order:
        dtype = model.dtypes.get(name, F32)
        raw = encode(np.asarray(model.tensors[name]), dtype)
        shape = np.asarray(model.tensors[name]).shape
        directory.append(_pack_string(name) + struct.pack("<II", dtype, len(shape)) +
                         struct.pack(f"<{len(shape)}q", *shape) + struct.pack("<Q", offset))
        blobs.append((offset, raw))
        offset = _align(offset + len(raw))
    data_bytes = offset
    body = meta + b"".join(directory)
    data_offset = _align(HEADER_BYTES + len(body))
    file_bytes = data_offset + data_bytes + TRAILER_BYTES
    out = bytearray(file_bytes)
    struct.pack_into("<4sIIIQQQQQII", out, 0, MAGIC, VERSION, BYTE_ORDER, HEADER_BYTES, n_meta, len(order),
                     data_offset, data_bytes, file_bytes, CHECKSUM_XXH64, 0)
    out[HEADER_BYTES:HEADER_BYTES + len(body)] = body
    for off, raw in blobs:
        out[data_offset + off:data_offset + off + len(raw)] = raw
    struct.pack_into("<Q8s", out, file_bytes - TRAILER_BYTES, xxh64(memoryview(out)[:file_bytes - TRAILER_BYTES]), END_MAGIC)
    return bytes(out)


def write(path: str, model: Model) -> None:
    """Writes atomically: a temporary file in the same folder, then rename."""
    data = serialize(model, path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=os.path.basename(path) + ".tmp.", dir=folder)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp makes 0600; a weight file is as readable as any output
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class _Cursor:
    def __init__(self, where: str, buf: bytes, pos: int, end: int):
        self.where, self.buf, self.pos, self.end = where, buf, pos, end

    def take(self, n: int, what: str) -> bytes:
        if n > self.end - self.pos:
            raise M2dwError(f"{self.where}: {what} at offset {self.pos:#x} needs {n} bytes, only "
                            f"{self.end - self.pos} are left before the data section at {self.end:#x}")
        b = self.buf[self.pos:self.pos + n]
        self.pos += n
        return b

    def unpack(self, fmt: str, what: str):
        return struct.unpack(fmt, self.take(struct.calcsize(fmt), what))[0]

    def string(self, limit: int, what: str) -> bytes:
        at = self.pos
        n = self.unpack("<Q", what + " length")
        if n > limit:
            raise M2dwError(f"{self.where}: {what} at offset {at:#x}: length {n} exceeds the limit of {limit} bytes")
        return self.take(n, what)


def _read_value(c: _Cursor, t: int, what: str, in_array: bool = False):
    if t == T_I64:
        return c.unpack("<q", what)
    if t == T_F64:
        return c.unpack("<d", what)
    if t == T_BOOL:
        b = c.unpack("<B", what)
        if b > 1:
            raise M2dwError(f"{c.where}: {what}: bool byte is {b}, expected 0 or 1")
        return bool(b)
    if t == T_STRING:
        return c.string(MAX_STRING_BYTES, what).decode("utf-8", errors="surrogateescape")
    if t == T_ARRAY and not in_array:
        elem = c.unpack("<I", what + " element type")
        if elem > T_STRING:
            raise M2dwError(f"{c.where}: {what}: element type {elem} is not 0 i64, 1 f64, 2 bool or 3 string")
        n = c.unpack("<Q", what + " element count")
        if n > MAX_ARRAY_COUNT or n > (c.end - c.pos) // (1 if elem == T_BOOL else 8):
            raise M2dwError(f"{c.where}: {what}: {n} elements cannot fit before the data section")
        return (elem, [_read_value(c, elem, f"{what} element {i}", True) for i in range(n)])
    raise M2dwError(f"{c.where}: {what}: value type {t} is unknown")


def parse(buf: bytes, where: str = "m2dw") -> Model:
    """Validates and decodes a whole file image; M2dwError names the field and offset."""
    size = len(buf)
    if size < HEADER_BYTES + TRAILER_BYTES:
        raise M2dwError(f"{where}: truncated: the header and trailer need 80 bytes, file has {size}")
    if buf[:4] != MAGIC:
        raise M2dwError(f"{where}: not an m2d weight file (magic {buf[:4]!r}, expected b'M2DW')")
    (_, version, byte_order, header_bytes, n_meta, n_tensors, data_offset, data_bytes, file_bytes,
     checksum_kind, _) = struct.unpack_from("<4sIIIQQQQQII", buf, 0)
    if byte_order != BYTE_ORDER:
        raise M2dwError(f"{where}: byte-order mark {byte_order:#x}, expected 0x1020304")
    if version == 0 or version > VERSION:
        raise M2dwError(f"{where}: version {version} is not one this reader knows (<= {VERSION})")
    if file_bytes != size:
        raise M2dwError(f"{where}: {'truncated: ' if file_bytes > size else ''}the header says the file has "
                        f"{file_bytes} bytes, it has {size}")
    if header_bytes < HEADER_BYTES or header_bytes % 8 or header_bytes > size - TRAILER_BYTES:
        raise M2dwError(f"{where}: header_bytes = {header_bytes} is not a multiple of 8 within [64, file size - 16]")
    if data_offset % ALIGN or not header_bytes <= data_offset <= size - TRAILER_BYTES:
        raise M2dwError(f"{where}: data_offset = {data_offset:#x} is not a multiple of 64 inside the file")
    if data_bytes != size - TRAILER_BYTES - data_offset:
        raise M2dwError(f"{where}: data_bytes = {data_bytes}, expected {size - TRAILER_BYTES - data_offset}")
    if checksum_kind != CHECKSUM_XXH64:
        raise M2dwError(f"{where}: checksum kind {checksum_kind} is unknown (1 = XXH64)")
    if n_meta > MAX_METADATA_COUNT or n_tensors > MAX_TENSOR_COUNT:
        raise M2dwError(f"{where}: metadata_count {n_meta} / tensor_count {n_tensors} over the limits")
    stored, end = struct.unpack_from("<Q8s", buf, size - TRAILER_BYTES)
    if end != END_MAGIC:
        raise M2dwError(f"{where}: end marker {end!r}, expected b'M2DW_END'")
    computed = xxh64(memoryview(buf)[:size - TRAILER_BYTES])
    if stored != computed:
        raise M2dwError(f"{where}: checksum mismatch: the trailer says {stored:#x}, the bytes hash to {computed:#x} (XXH64)")

    c = _Cursor(where, buf, header_bytes, data_offset)
    meta: Dict[str, Tuple[int, object]] = {}
    for i in range(n_meta):
        key = c.string(MAX_KEY_BYTES, f"metadata entry {i} key").decode("ascii", errors="replace")
        t = c.unpack("<I", f"metadata entry {i} '{key}' type")
        if key in meta:
            raise M2dwError(f"{where}: metadata key '{key}' appears twice")
        meta[key] = (t, _read_value(c, t, f"metadata entry {i} '{key}'"))
    arch = arch_from_metadata(meta, where)
    check_arch(arch, where)
    entries = []
    for i in range(n_tensors):
        at = c.pos
        name = c.string(MAX_NAME_BYTES, f"tensor entry {i} name").decode("ascii", errors="replace")
        what = f"tensor '{name}' (entry {i}, offset {at:#x})"
        dtype, rank = c.unpack("<I", what + " dtype"), c.unpack("<I", what + " rank")
        if dtype not in DTYPE_NAMES:
            raise M2dwError(f"{where}: {what}: dtype {dtype} is unknown (0 f32, 1 f16, 2 bf16)")
        if rank > MAX_RANK:
            raise M2dwError(f"{where}: {what}: rank {rank} exceeds {MAX_RANK}")
        shape = tuple(c.unpack("<q", f"{what} dimension {d}") for d in range(rank))
        if any(not 0 <= d <= 1 << 31 for d in shape):
            raise M2dwError(f"{where}: {what}: a dimension of {list(shape)} is outside [0, 2^31]")
        offset = c.unpack("<Q", what + " offset")
        nbytes = int(np.prod(shape, dtype=object)) * DTYPE_BYTES[dtype]
        if offset % ALIGN or offset + nbytes > data_bytes:
            raise M2dwError(f"{where}: {what}: {nbytes} bytes at data offset {offset:#x} are not 64-aligned "
                            f"inside the data section ({data_bytes} bytes)")
        if any(e[0] == name for e in entries):
            raise M2dwError(f"{where}: {what}: the name appears twice")
        entries.append((name, dtype, shape, offset, nbytes, what))
    if _align(c.pos) != data_offset or any(buf[c.pos:data_offset]):
        raise M2dwError(f"{where}: the directory ends at {c.pos:#x}; the data section should follow at the next "
                        f"multiple of 64 after zero padding, not at {data_offset:#x}")
    if _align(max([o + n for _, _, _, o, n, _ in entries], default=0)) != data_bytes:
        raise M2dwError(f"{where}: the tensors do not end where the data section does")
    spans = sorted((o, o + n, name) for name, _, _, o, n, _ in entries)
    for (_, end0, n0), (s1, _, n1) in zip(spans, spans[1:]):
        if s1 < end0:
            raise M2dwError(f"{where}: tensor '{n1}' overlaps tensor '{n0}'")
    expected = dict(expected_tensors(arch))
    tensors, dtypes = {}, {}
    for name, dtype, shape, offset, nbytes, what in entries:
        want = (arch["num_classes"],) * 2 if name == TRANSITION else expected.get(name)
        if want is None:
            raise M2dwError(f"{where}: {what} is not a tensor of the model m2d.arch.* describes")
        if tuple(want) != shape:
            raise M2dwError(f"{where}: {what}: shape {list(shape)}, expected {list(want)} from m2d.arch.*")
        raw = buf[data_offset + offset:data_offset + offset + nbytes]
        tensors[name] = decode(raw, dtype, shape)
        dtypes[name] = dtype
    missing = [n for n in expected if n not in tensors]
    if missing:
        raise M2dwError(f"{where}: tensor '{missing[0]}' is missing (expected shape {list(expected[missing[0]])} "
                        f"from m2d.arch.*); {len(missing)} of {len(expected)} expected tensors are missing")
    if TRANSITION in tensors:
        if dtypes[TRANSITION] != F32:
            raise M2dwError(f"{where}: tensor 'transition' must be f32")
        check_transition(tensors[TRANSITION], arch["num_classes"], where)
    k = arch["num_classes"]
    for key, elem in DANCE_KEYS:
        if key in meta:
            t, v = meta[key]
            if t != T_ARRAY or v[0] != elem or len(v[1]) != k:
                raise M2dwError(f"{where}: {key} must be an array of {k} {TYPE_NAMES[elem]}")
    settings = {key: v for key, v in meta.items() if key not in ARCH_KEYS}
    return Model(arch, settings, tensors, dtypes)


def read(path: str) -> Model:
    with open(path, "rb") as f:
        buf = f.read()
    return parse(buf, path)


# ---------------------------------------------------------------- command line ---------------
def _value_text(t: int, v) -> str:
    if t == T_ARRAY:
        elem, items = v
        shown = [_value_text(elem, x) for x in items[:6]]
        more = f", ... ({len(items)} {TYPE_NAMES[elem]})" if len(items) > 8 else \
            "".join(", " + _value_text(elem, x) for x in items[6:])
        return "[" + ", ".join(shown) + more + "]"
    if t == T_STRING:
        return '"' + v + '"'
    if t == T_BOOL:
        return "true" if v else "false"
    if t == T_F64:
        return f"{v:.9g}"
    return str(v)


def main(argv: List[str]) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="m2dw.py", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p_info = sub.add_parser("info", help="metadata, tensors and parameter counts")
    p_info.add_argument("file")
    p_info.add_argument("--tensors", action="store_true")
    sub.add_parser("verify", help="full validation").add_argument("file")
    p_copy = sub.add_parser("copy", help="read and write again (the canonical layout)")
    p_copy.add_argument("src")
    p_copy.add_argument("dst")
    args = ap.parse_args(argv)
    try:
        if args.cmd == "info":
            m = read(args.file)
            print(f"{args.file}: m2d weight file, version {VERSION}, {os.path.getsize(args.file):,d} bytes")
            for key, t, v in m.metadata_entries():
                print(f"  {key} = {_value_text(t, v)}")
            for net in NETWORKS:
                n = parameter_count(m.arch, net)
                if n:
                    print(f"  {net:15s} {n:14,d} parameters")
            if args.tensors:
                for name, t in m.tensors.items():
                    print(f"  {name:48s} {DTYPE_NAMES[m.dtypes[name]]:4s} {list(t.shape)}")
        elif args.cmd == "verify":
            m = read(args.file)
            print(f"{args.file}: ok ({len(m.tensors)} tensors)")
        elif args.cmd == "copy":
            write(args.dst, read(args.src))
    except M2dwError as e:
        print(f"m2dw.py: {e}", file=sys.stderr)
        return 3
    except OSError as e:
        print(f"m2dw.py: {e}", file=sys.stderr)
        return 4
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
