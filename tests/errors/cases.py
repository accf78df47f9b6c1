"""The cases of the bad-input matrix (docs/errors.md). Each function builds its inputs under
ctx.tmp and returns what the run must do (bad_input_matrix.Expect). Messages are matched as
regexes against stderr; the first line of each is what docs/errors.md shows."""
import os
import shutil
import struct
import subprocess

import numpy as np

from bad_input_matrix import (BAD_ARGUMENT, BAD_FILE, IO_ERROR, OK, PARTIAL, UNSUPPORTED, Expect, case, tone,
                              write_long_wav, write_npy, write_wav, _write_wav_bytes)

# ---- shared inputs ---------------------------------------------------------------------------

def fixture(ctx):
    """The valid model (K = 3) and library this build's writers make (make_fixture.cpp)."""
    def make():
        d = ctx.path("fixture", "x")[:-2]
        subprocess.run([ctx.fixture, d], check=True)
        return d
    return ctx.cached("fixture", make)


def model(ctx):
    return os.path.join(fixture(ctx), "model.m2dw")


def library(ctx):
    return os.path.join(fixture(ctx), "library")


def good_song(ctx, name="good.wav", seconds=6.0, rate=22050):
    p = ctx.path("songs", name)
    if not os.path.exists(p):
        write_wav(p, tone(seconds, rate), rate)
    return p


def good_tensor(ctx, n=2):
    p = ctx.path("tensors", "x%d.npy" % n)
    if not os.path.exists(p):
        rng = np.random.default_rng(1)
        write_npy(p, rng.standard_normal((n, 1, 128, 128)).astype(np.float32))
    return p


def model_bytes(ctx):
    with open(model(ctx), "rb") as f:
        return bytearray(f.read())


def write(path, data):
    with open(path, "wb") as f:
        f.write(data)
    return path


def analyze(ctx, audio, out=None, extra=()):
    if out is None:
        os.makedirs(ctx.out(), exist_ok=True)
        out = ctx.out("analysis.json")
    return [ctx.tool("analyze"), audio, "--json", out] + list(extra), out


def infer_tensor(ctx, model_path, tensor, out_dir=None, extra=()):
    out_dir = out_dir or ctx.out("tensors")
    return [ctx.tool("infer"), "--model", model_path, "--input-tensor", tensor, "--output-dir", out_dir] + list(extra), out_dir


def infer_audio(ctx, songs, out_dir=None, lib=None, mdl=None, extra=()):
    out_dir = out_dir or ctx.out("choreo")
    argv = [ctx.tool("infer"), "--model", mdl or model(ctx), "--library", lib or library(ctx), "--out-dir", out_dir]
    return argv + list(extra) + list(songs), out_dir


def outputs_of(out_dir, names):
    return [os.path.join(out_dir, n) for n in names]


TENSOR_OUTPUTS = ["logits.npy", "u.npy", "ft.npy", "mel.npy", "melody.npy", "rhythm.npy"]


# ---- weight file -----------------------------------------------------------------------------

@case("weights-empty", "weight file", "convert", "empty file")
def _(ctx):
    p = write(ctx.path("w", "empty.m2dw"), b"")
    return Expect([ctx.tool("convert"), "verify", p], BAD_FILE, [r"empty\.m2dw: truncated"])


@case("weights-truncated-header", "weight file", "convert", "first 40 bytes only")
def _(ctx):
    p = write(ctx.path("w", "head.m2dw"), model_bytes(ctx)[:40])
    return Expect([ctx.tool("convert"), "verify", p], BAD_FILE, [r"head\.m2dw: truncated"])


@case("weights-truncated-data", "weight file", "infer", "cut in the middle of the data (tensor mode)")
def _(ctx):
    b = model_bytes(ctx)
    p = write(ctx.path("w", "half.m2dw"), b[:len(b) // 2])
    argv, out = infer_tensor(ctx, p, good_tensor(ctx))
    return Expect(argv, BAD_FILE, [r"half\.m2dw: truncated: the header says the file has \d+ bytes, it has \d+"],
                  absent=[out])


@case("weights-wrong-type", "weight file", "convert", "a WAV file given as the model")
def _(ctx):
    p = ctx.path("w", "song.m2dw")
    shutil.copy(good_song(ctx), p)
    return Expect([ctx.tool("convert"), "info", p], BAD_FILE, [r"song\.m2dw: not an m2d weight file"])


@case("weights-newer-version", "weight file", "convert", "format version 99")
def _(ctx):
    b = model_bytes(ctx)
    b[4:8] = struct.pack("<I", 99)
    p = write(ctx.path("w", "v99.m2dw"), b)
    return Expect([ctx.tool("convert"), "verify", p], UNSUPPORTED, [r"v99\.m2dw: version 99 is newer than this build"])


@case("weights-int8-unquantised", "weight file", "infer", "--precision int8 on a file without int8 tensors")
def _(ctx):
    argv, out = infer_tensor(ctx, model(ctx), good_tensor(ctx), extra=["--precision", "int8"])
    return Expect(argv, BAD_ARGUMENT, [r"model\.m2dw: precision int8: the file has no int8 tensors; quantise it with "
                                       r"m2d-convert quantize"], absent=[out])


def quantize_calibration(ctx, name, phrases, message):
    """m2d-convert quantize on the calibration array `phrases`: refused with `message`, no output."""
    p = ctx.path("n", name)
    write_npy(p, phrases)
    out = ctx.out("int8.m2dw")
    return Expect([ctx.tool("convert"), "quantize", model(ctx), out, "--calibration", p], BAD_ARGUMENT, [message],
                  absent=[out])


@case("quantize-calibration-shape", "NPY", "convert", "calibration phrases of shape [2,128,128]")
def _(ctx):
    return quantize_calibration(ctx, "calibration.npy", np.zeros((2, 128, 128), dtype=np.float32),
                                r"calibration\.npy: shape \[2, 128, 128\], expected \[N, 1, 128, 128\]")


@case("quantize-calibration-int", "NPY", "convert", "calibration phrases of dtype int32")
def _(ctx):
    return quantize_calibration(ctx, "calibration_int.npy", np.zeros((2, 1, 128, 128), dtype=np.int32),
                                r"calibration_int\.npy: the phrases must be float32 \(or float64\)")


@case("quantize-calibration-nan", "NPY", "convert", "calibration phrases with a NaN")
def _(ctx):
    x = np.zeros((2, 1, 128, 128), dtype=np.float32)
    x[1, 0, 3, 4] = np.nan
    return quantize_calibration(ctx, "calibration_nan.npy", x,
                                r"calibration_nan\.npy: phrase 1, element 388 is not finite")


@case("weights-huge-counts", "weight file", "convert", "metadata_count 2^40 (huge header)")
def _(ctx):
    b = model_bytes(ctx)
    b[16:24] = struct.pack("<Q", 1 << 40)
    p = write(ctx.path("w", "huge.m2dw"), b)
    return Expect([ctx.tool("convert"), "verify", p], BAD_FILE, [r"huge\.m2dw: metadata_count = 1099511627776"],
                  max_rss_mb=400)


@case("weights-checksum", "weight file", "infer", "one data byte flipped (tensor mode)")
def _(ctx):
    b = model_bytes(ctx)
    b[len(b) - 100] ^= 0x40
    p = write(ctx.path("w", "flip.m2dw"), b)
    argv, out = infer_tensor(ctx, p, good_tensor(ctx))
    return Expect(argv, BAD_FILE, [r"flip\.m2dw: checksum mismatch"], absent=[out])


@case("weights-missing", "weight file", "infer", "no such file (audio mode)")
def _(ctx):
    argv, out = infer_audio(ctx, [good_song(ctx)], mdl=ctx.path("w", "nope.m2dw"))
    return Expect(argv, IO_ERROR, [r"nope\.m2dw: cannot open weight file: No such file"], absent=[out])


@case("weights-directory", "weight file", "convert", "a folder given as the model")
def _(ctx):
    d = ctx.path("w", "dir.m2dw", "x")[:-2]
    os.makedirs(d, exist_ok=True)
    return Expect([ctx.tool("convert"), "verify", d], IO_ERROR, [r"dir\.m2dw: not a regular file"])


@case("weights-batch-verify", "weight file", "convert", "verify good + truncated + good")
def _(ctx):
    b = model_bytes(ctx)
    bad = write(ctx.path("w", "cut.m2dw"), b[:1000])
    return Expect([ctx.tool("convert"), "verify", model(ctx), bad, model(ctx)], PARTIAL, [r"m2d-convert: .*cut\.m2dw"])


@case("weights-convert-output-kept-on-error", "weight file", "convert", "fp16 of a truncated file")
def _(ctx):
    b = model_bytes(ctx)
    bad = write(ctx.path("w", "cut2.m2dw"), b[:len(b) - 5])
    os.makedirs(ctx.out(), exist_ok=True)
    out = ctx.out("half.m2dw")
    return Expect([ctx.tool("convert"), "fp16", bad, out], BAD_FILE, [r"cut2\.m2dw: truncated"], absent=[out],
                  no_tmp=[os.path.dirname(out)])


# ---- NPY (m2d-infer tensor mode) -------------------------------------------------------------

@case("npy-empty", "NPY", "infer", "empty .npy")
def _(ctx):
    p = write(ctx.path("n", "empty.npy"), b"")
    argv, out = infer_tensor(ctx, model(ctx), p)
    return Expect(argv, BAD_FILE, [r"empty\.npy: not a valid \.npy file: file is 0 bytes"], absent=[out])


@case("npy-truncated", "NPY", "infer", "data cut short")
def _(ctx):
    with open(good_tensor(ctx), "rb") as f:
        b = f.read()
    p = write(ctx.path("n", "cut.npy"), b[:len(b) - 7])
    argv, out = infer_tensor(ctx, model(ctx), p)
    return Expect(argv, BAD_FILE, [r"cut\.npy: not a valid \.npy file: shape .* needs \d+ data bytes, the file has \d+"],
                  absent=[out])


@case("npy-wrong-dtype", "NPY", "infer", "int32 tensor")
def _(ctx):
    p = ctx.path("n", "int.npy")
    write_npy(p, np.zeros((1, 1, 128, 128), dtype=np.int32))
    argv, out = infer_tensor(ctx, model(ctx), p)
    return Expect(argv, BAD_ARGUMENT, [r"int\.npy: input tensor must be float32"], absent=[out])


@case("npy-wrong-shape", "NPY", "infer", "shape [2,128,128]")
def _(ctx):
    p = ctx.path("n", "shape.npy")
    write_npy(p, np.zeros((2, 128, 128), dtype=np.float32))
    argv, out = infer_tensor(ctx, model(ctx), p)
    return Expect(argv, BAD_ARGUMENT, [r"shape\.npy: shape \[2,128,128\], expected \[N,1,128,128\]"], absent=[out])


@case("npy-huge-header", "NPY", "infer", "v2 header_len 2^31")
def _(ctx):
    b = b"\x93NUMPY\x02\x00" + struct.pack("<I", 1 << 31) + b"{'descr': '<f4', "
    p = write(ctx.path("n", "huge.npy"), b)
    argv, out = infer_tensor(ctx, model(ctx), p)
    return Expect(argv, BAD_FILE, [r"huge\.npy: not a valid \.npy file: header of 2147483648 bytes is implausibly large"],
                  absent=[out], max_rss_mb=400)


@case("npy-shape-overflow", "NPY", "infer", "shape whose element count overflows int64")
def _(ctx):
    h = "{'descr': '<f4', 'fortran_order': False, 'shape': (%d, %d, %d, 0), }" % ((1 << 62,) * 3)
    h += " " * (63 - (10 + len(h)) % 64) + "\n"
    p = write(ctx.path("n", "ovf.npy"), b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h.encode())
    argv, out = infer_tensor(ctx, model(ctx), p)
    return Expect(argv, BAD_FILE, [r"ovf\.npy: not a valid \.npy file: shape .* has more elements than fit in 64 bits"],
                  absent=[out])


@case("npy-nan", "NPY", "infer", "NaN and Inf in the input tensor")
def _(ctx):
    x = np.zeros((1, 1, 128, 128), dtype=np.float32)
    x[0, 0, 5, 7] = np.nan
    x[0, 0, 9, 9] = np.inf
    p = ctx.path("n", "nan.npy")
    write_npy(p, x)
    argv, out = infer_tensor(ctx, model(ctx), p)
    return Expect(argv, BAD_ARGUMENT, [r"nan\.npy: element 647 is not finite"], absent=[out])


@case("npy-fortran", "NPY", "infer", "Fortran-order array")
def _(ctx):
    p = ctx.path("n", "fortran.npy")
    np.save(p, np.asfortranarray(np.zeros((1, 1, 128, 128), dtype=np.float32).transpose(3, 2, 1, 0)))
    argv, out = infer_tensor(ctx, model(ctx), p)
    return Expect(argv, BAD_FILE, [r"fortran\.npy: not a valid \.npy file: Fortran-order"], absent=[out])


# ---- audio (m2d-analyze; m2d-infer for the batch) --------------------------------------------

@case("audio-empty", "audio", "analyze", "empty file")
def _(ctx):
    p = write(ctx.path("a", "empty.wav"), b"")
    argv, out = analyze(ctx, p)
    return Expect(argv, BAD_FILE, [r"empty\.wav: not a readable audio file"], absent=[out])


@case("audio-truncated-header", "audio", "analyze", "WAV cut inside its header (30 bytes)")
def _(ctx):
    with open(good_song(ctx), "rb") as f:
        b = f.read(30)
    p = write(ctx.path("a", "cut.wav"), b)
    argv, out = analyze(ctx, p)
    return Expect(argv, BAD_FILE, [r"cut\.wav: not a readable audio file"], absent=[out])


@case("audio-truncated-data", "audio", "analyze", "WAV whose data chunk claims 10x the bytes present",)
def _(ctx):
    x = tone(3.0, 22050)
    data = np.round(x * 32767).astype("<i2").tobytes()
    p = ctx.path("a", "short_data.wav")
    _write_wav_bytes(p, data, 22050, 1, 16, 1, declared_bytes=10 * len(data))
    argv, out = analyze(ctx, p)
    return Expect(argv, OK, present=[out], note="libsndfile reads the frames that are there (3 s)")


@case("audio-not-audio", "audio", "analyze", "a text file named .wav (wrong type)")
def _(ctx):
    p = write(ctx.path("a", "text.wav"), b"this is not audio\n" * 100)
    argv, out = analyze(ctx, p)
    return Expect(argv, BAD_FILE, [r"text\.wav: not a readable audio file"], absent=[out])


@case("audio-missing", "audio", "analyze", "no such file")
def _(ctx):
    argv, out = analyze(ctx, ctx.path("a", "nope.wav"))
    return Expect(argv, IO_ERROR, [r"nope\.wav: cannot open"], absent=[out])


@case("audio-nan", "audio", "analyze", "float WAV with a NaN sample")
def _(ctx):
    x = tone(2.0, 22050)
    x[1234, 0] = np.nan
    p = ctx.path("a", "nan.wav")
    write_wav(p, x, 22050, fmt="float")
    argv, out = analyze(ctx, p)
    return Expect(argv, BAD_FILE, [r"nan\.wav: sample 1234 is not finite"], absent=[out])


@case("audio-inf", "audio", "analyze", "float WAV with +Inf samples")
def _(ctx):
    x = tone(2.0, 22050)
    x[500:600, 0] = np.inf
    p = ctx.path("a", "inf.wav")
    write_wav(p, x, 22050, fmt="float")
    argv, out = analyze(ctx, p)
    return Expect(argv, BAD_FILE, [r"inf\.wav: sample 500 is not finite"], absent=[out])


@case("audio-denormal", "audio", "analyze", "float WAV of denormal samples (1e-40)")
def _(ctx):
    x = np.full((22050 * 2, 1), 1e-40)
    x[::2] *= -1
    p = ctx.path("a", "denormal.wav")
    write_wav(p, x, 22050, fmt="float")
    argv, out = analyze(ctx, p)
    return Expect(argv, OK, present=[out], note="analysed; no beats")


@case("audio-silence", "audio", "analyze", "10 s of digital silence")
def _(ctx):
    p = ctx.path("a", "silence.wav")
    write_wav(p, np.zeros((22050 * 10, 1)), 22050)
    argv, out = analyze(ctx, p)
    return Expect(argv, OK, present=[out], note="tempo 0, no beats")


@case("audio-dc", "audio", "analyze", "constant 0.5 (DC)")
def _(ctx):
    p = ctx.path("a", "dc.wav")
    write_wav(p, np.full((22050 * 5, 1), 0.5), 22050)
    argv, out = analyze(ctx, p)
    return Expect(argv, OK, present=[out], note="no beats")


@case("audio-clipping", "audio", "analyze", "square-clipped tone at full scale, float WAV up to +-4")
def _(ctx):
    x = np.clip(4 * tone(5.0, 22050), -4, 4)
    p = ctx.path("a", "clip.wav")
    write_wav(p, x, 22050, fmt="float")
    argv, out = analyze(ctx, p)
    return Expect(argv, OK, present=[out])


@case("audio-0.2s", "audio", "analyze", "a 0.2 s clip")
def _(ctx):
    p = ctx.path("a", "short.wav")
    write_wav(p, tone(0.2, 22050), 22050)
    argv, out = analyze(ctx, p)
    return Expect(argv, OK, present=[out], note="analysed; too short for beats")


@case("audio-0.2s-infer", "audio", "infer", "a 0.2 s clip through the main job")
def _(ctx):
    p = ctx.path("a", "short_song.wav")
    write_wav(p, tone(0.2, 22050), 22050)
    argv, out = infer_audio(ctx, [p])
    return Expect(argv, PARTIAL, [r"m2d-infer: .*short_song\.wav: 0 beats found; a choreography needs a pulse"],
                  absent=outputs_of(out, ["short_song.json"]), no_tmp=[out], prefix=False,
                  note="a batch of one: exit 1")


@case("audio-2h", "audio", "analyze", "a 2-hour clip, 8 kHz mono (bounded memory)", slow=True)
def _(ctx):
    p = ctx.path("a", "two_hours.wav")
    write_long_wav(p, 2 * 3600, 8000)
    argv, out = analyze(ctx, p)
    return Expect(argv, OK, present=[out], max_rss_mb=4096, timeout=1100, note="analysed")


def _rate_case(rate):
    @case("audio-rate-%d" % rate, "audio", "analyze", "%d Hz" % rate)
    def _(ctx):
        p = ctx.path("a", "rate%d.wav" % rate)
        write_wav(p, tone(3.0, rate), rate)
        argv, out = analyze(ctx, p)
        return Expect(argv, OK, present=[out], note="resampled to 22050 Hz" if rate != 22050 else "")


for _r in (8000, 11025, 44100, 48000, 96000, 192000):
    _rate_case(_r)


def _channel_case(ch):
    @case("audio-channels-%d" % ch, "audio", "analyze", "%d channels" % ch)
    def _(ctx):
        p = ctx.path("a", "ch%d.wav" % ch)
        x = tone(3.0, 22050, ch=ch)
        x = x * (np.arange(ch) + 1) / ch
        write_wav(p, x, 22050)
        argv, out = analyze(ctx, p)
        return Expect(argv, OK, present=[out], note="downmixed to mono")


for _c in (1, 2, 6, 8):
    _channel_case(_c)


@case("audio-rate-zero", "audio", "analyze", "WAV header declaring 0 Hz")
def _(ctx):
    data = np.zeros(1000, dtype="<i2").tobytes()
    p = ctx.path("a", "zero_rate.wav")
    _write_wav_bytes(p, data, 0, 1, 16, 1)
    argv, out = analyze(ctx, p)
    return Expect(argv, BAD_FILE, [r"zero_rate\.wav: "], absent=[out])


@case("audio-channels-1000", "audio", "analyze", "WAV header declaring 1000 channels")
def _(ctx):
    data = np.zeros(4000, dtype="<i2").tobytes()
    p = ctx.path("a", "ch1000.wav")
    _write_wav_bytes(p, data, 22050, 1000, 16, 1)
    argv, out = analyze(ctx, p)
    return Expect(argv, BAD_FILE, [r"ch1000\.wav: "], absent=[out])


# ---- dance library (m2d-infer audio mode) ----------------------------------------------------

def bad_library(ctx, name, edit=None, index=None):
    d = ctx.path("lib", name, "x")[:-2]
    if os.path.exists(d):
        shutil.rmtree(d)
    shutil.copytree(library(ctx), d)
    if index is not None:
        write(os.path.join(d, "library.json"), index)
    if edit:
        import json
        with open(os.path.join(d, "library.json")) as f:
            doc = json.load(f)
        edit(doc, d)
        with open(os.path.join(d, "library.json"), "w") as f:
            json.dump(doc, f)
    return d


@case("library-missing", "library", "infer", "no such folder")
def _(ctx):
    argv, out = infer_audio(ctx, [good_song(ctx)], lib=os.path.join(ctx.tmp, "lib", "nope"))
    return Expect(argv, IO_ERROR, [r"lib/nope: dance library folder not found"], absent=[out])


@case("library-empty-index", "library", "infer", "empty library.json")
def _(ctx):
    d = bad_library(ctx, "empty", index=b"")
    argv, out = infer_audio(ctx, [good_song(ctx)], lib=d)
    return Expect(argv, BAD_FILE, [r"library\.json: not valid JSON"], absent=[out])


@case("library-truncated-index", "library", "infer", "library.json cut in half")
def _(ctx):
    with open(os.path.join(library(ctx), "library.json"), "rb") as f:
        b = f.read()
    d = bad_library(ctx, "cut", index=b[:len(b) // 2])
    argv, out = infer_audio(ctx, [good_song(ctx)], lib=d)
    return Expect(argv, BAD_FILE, [r"library\.json: not valid JSON"], absent=[out])


@case("library-newer-version", "library", "infer", "version 7")
def _(ctx):
    d = bad_library(ctx, "v7", edit=lambda doc, d: doc.update(version=7))
    argv, out = infer_audio(ctx, [good_song(ctx)], lib=d)
    return Expect(argv, UNSUPPORTED, [r"library\.json: version 7 is not the one this build reads"], absent=[out])


@case("library-wrong-type", "library", "infer", "beats is a string")
def _(ctx):
    def edit(doc, d):
        doc["phrases"][1]["beats"] = "four"
    d = bad_library(ctx, "type", edit=edit)
    argv, out = infer_audio(ctx, [good_song(ctx)], lib=d)
    return Expect(argv, BAD_FILE, [r"phrases\[1\] \('d1'\): field 'beats' must be a number"], absent=[out])


@case("library-missing-clip", "library", "infer", "a clip file deleted")
def _(ctx):
    d = bad_library(ctx, "noclip", edit=lambda doc, d: os.remove(os.path.join(d, "clip2.npy")))
    argv, out = infer_audio(ctx, [good_song(ctx)], lib=d)
    return Expect(argv, IO_ERROR, [r"phrases\[2\] \('d2'\): clip '.*clip2\.npy' not found"], absent=[out])


@case("library-nan-clip", "library", "infer", "a clip with a NaN joint position")
def _(ctx):
    def edit(doc, d):
        x = np.load(os.path.join(d, "clip0.npy"))
        x[3, 4, 1] = np.nan
        np.save(os.path.join(d, "clip0.npy"), x)
    d = bad_library(ctx, "nanclip", edit=edit)
    argv, out = infer_audio(ctx, [good_song(ctx)], lib=d)
    return Expect(argv, BAD_FILE, [r"clip0\.npy: clip holds a non-finite position"], absent=[out])


@case("library-k-mismatch", "library", "infer", "library with 2 phrases for a K = 3 model")
def _(ctx):
    d = bad_library(ctx, "k2", edit=lambda doc, d: doc.update(phrases=doc["phrases"][:2]))
    argv, out = infer_audio(ctx, [good_song(ctx)], lib=d)
    return Expect(argv, BAD_ARGUMENT, [r"the model predicts K = 3 dance phrases but library '.*' has 2"], absent=[out])


# ---- JSONL (m2d-coascent) --------------------------------------------------------------------

def jsonl_lines(n, width, labelled, song="a.wav"):
    import json
    rng = np.random.default_rng(2)
    out = []
    for i in range(n):
        r = {"song": song, "index": i, "start": 2.0 * i, "end": 2.0 * i + 2, "u": [float(v) for v in rng.standard_normal(width)]}
        if labelled:
            r["dance_id"] = "d%d" % (i % 3)
            r["style"] = "test"
        out.append(json.dumps(r))
    return out


def coascent(ctx, labelled, unlabelled, out=None, extra=()):
    if out is None:
        os.makedirs(ctx.out(), exist_ok=True)
        out = ctx.out("trained.m2dw")
    return [ctx.tool("coascent"), "--model", model(ctx), "--labelled", labelled, "--unlabelled", unlabelled,
            "--out", out, "--rounds", "1", "--epochs", "1"] + list(extra), out


def good_jsonl(ctx, labelled):
    p = ctx.path("j", "good_%s.jsonl" % ("l" if labelled else "u"))
    if not os.path.exists(p):
        with open(p, "w") as f:
            f.write("\n".join(jsonl_lines(12, 64, labelled)) + "\n")
    return p


@case("jsonl-empty", "JSONL", "coascent", "empty labelled file")
def _(ctx):
    p = write(ctx.path("j", "empty.jsonl"), b"")
    argv, out = coascent(ctx, p, good_jsonl(ctx, False))
    return Expect(argv, BAD_FILE, [r"empty\.jsonl"], absent=[out], no_tmp=[os.path.dirname(out)])


@case("jsonl-truncated", "JSONL", "coascent", "last line cut in the middle")
def _(ctx):
    text = "\n".join(jsonl_lines(6, 64, True))
    p = write(ctx.path("j", "cut.jsonl"), text[:len(text) - 40].encode())
    argv, out = coascent(ctx, p, good_jsonl(ctx, False))
    return Expect(argv, BAD_FILE, [r"cut\.jsonl:6"], absent=[out])


@case("jsonl-wrong-type", "JSONL", "coascent", "u is a string on line 3")
def _(ctx):
    lines = jsonl_lines(6, 64, True)
    lines[2] = lines[2].replace('"u": [', '"u": "oops", "x": [')
    p = write(ctx.path("j", "type.jsonl"), "\n".join(lines).encode())
    argv, out = coascent(ctx, p, good_jsonl(ctx, False))
    return Expect(argv, BAD_FILE, [r"type\.jsonl:3"], absent=[out])


@case("jsonl-nan", "JSONL", "coascent", "NaN in an embedding")
def _(ctx):
    lines = jsonl_lines(6, 64, False)
    lines[4] = lines[4].replace('"u": [', '"u": [NaN, ', 1)
    p = write(ctx.path("j", "nan.jsonl"), "\n".join(lines).encode())
    argv, out = coascent(ctx, good_jsonl(ctx, True), p)
    return Expect(argv, BAD_FILE, [r"nan\.jsonl:5"], absent=[out])


@case("jsonl-width", "JSONL", "coascent", "an embedding of width 63 among 64")
def _(ctx):
    lines = jsonl_lines(6, 64, False)
    lines[3] = jsonl_lines(6, 63, False)[3]
    p = write(ctx.path("j", "width.jsonl"), "\n".join(lines).encode())
    argv, out = coascent(ctx, good_jsonl(ctx, True), p)
    return Expect(argv, BAD_FILE, [r"width\.jsonl:4"], absent=[out])


@case("jsonl-unknown-dance", "JSONL", "coascent", "a dance_id the model doesn't have")
def _(ctx):
    lines = jsonl_lines(6, 64, True)
    lines[1] = lines[1].replace('"dance_id": "d1"', '"dance_id": "zz"')
    p = write(ctx.path("j", "unknown.jsonl"), "\n".join(lines).encode())
    argv, out = coascent(ctx, p, good_jsonl(ctx, False))
    return Expect(argv, BAD_FILE, [r"unknown\.jsonl:2.*zz"], absent=[out])


# ---- command-line options --------------------------------------------------------------------
# A parse error (unknown option, a value of the wrong type, a missing required option) is
# CLI11's own message ("... Run with --help for more information."), without the tool prefix,
# and exit code 2; a value that parses but is out of range is the tool's m2d::Error.

@case("cli-unknown-option", "options", "analyze", "--no-such-option")
def _(ctx):
    argv, out = analyze(ctx, good_song(ctx), extra=["--no-such-option"])
    return Expect(argv, BAD_ARGUMENT, [r"The following argument was not expected: --no-such-option"], absent=[out], prefix=False)


@case("cli-not-a-number", "options", "analyze", "--n-fft abc")
def _(ctx):
    argv, out = analyze(ctx, good_song(ctx), extra=["--n-fft", "abc"])
    return Expect(argv, BAD_ARGUMENT, [r"Could not convert: --n-fft = abc"], absent=[out], prefix=False)


@case("cli-out-of-range", "options", "analyze", "--n-mels 0")
def _(ctx):
    argv, out = analyze(ctx, good_song(ctx), extra=["--n-mels", "0"])
    return Expect(argv, BAD_ARGUMENT, [r"n_mels"], absent=[out])


@case("cli-missing-required", "options", "analyze", "no --json")
def _(ctx):
    return Expect([ctx.tool("analyze"), good_song(ctx)], BAD_ARGUMENT, [r"--json is required"], prefix=False)


@case("cli-threads-zero", "options", "infer", "--threads 0 (tensor mode)")
def _(ctx):
    argv, out = infer_tensor(ctx, model(ctx), good_tensor(ctx), extra=["--threads", "0"])
    return Expect(argv, BAD_ARGUMENT, [r"--threads: Value 0 not in range 1 to 1024"], absent=[out], prefix=False)


@case("cli-bad-choice", "options", "infer", "--decode sideways")
def _(ctx):
    argv, out = infer_audio(ctx, [good_song(ctx)], extra=["--decode", "sideways"])
    return Expect(argv, BAD_ARGUMENT, [r"sideways"], absent=[out], prefix=False)


@case("cli-convert-unknown-command", "options", "convert", "m2d-convert frobnicate")
def _(ctx):
    return Expect([ctx.tool("convert"), "frobnicate", model(ctx)], BAD_ARGUMENT, [r"A subcommand is required"],
                  prefix=False)


@case("cli-coascent-tau", "options", "coascent", "--tau 1.5")
def _(ctx):
    argv, out = coascent(ctx, good_jsonl(ctx, True), good_jsonl(ctx, False), extra=["--tau", "1.5"])
    return Expect(argv, BAD_ARGUMENT, [r"tau"], absent=[out])


# ---- outputs ---------------------------------------------------------------------------------

def readonly_dir(ctx, name):
    """A folder the tool can't write to. Root ignores permission bits, so as root this is a
    read-only tmpfs mount; otherwise chmod 555."""
    d = ctx.path("ro", name, "x")[:-2]
    os.makedirs(d, exist_ok=True)
    if os.geteuid() == 0:
        subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", d], check=True)
        ctx.mounts.append(d)
    else:
        os.chmod(d, 0o555)
    return d


def full_dir(ctx, name, kib=256):
    """A folder on a full disk: a tmpfs of `kib` KiB (root only). None when mounting is not
    possible; the caller then writes to /dev/full."""
    d = ctx.path("full", name, "x")[:-2]
    os.makedirs(d, exist_ok=True)
    if os.geteuid() != 0:
        return None
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=%dk" % kib, "tmpfs", d])
    if r.returncode != 0:
        return None
    ctx.mounts.append(d)
    return d


@case("out-unwritable", "output", "analyze", "--json into a read-only folder")
def _(ctx):
    d = readonly_dir(ctx, "analyze")
    out = os.path.join(d, "a.json")
    argv, _ = analyze(ctx, good_song(ctx), out=out)
    return Expect(argv, IO_ERROR, [r"a\.json: cannot create output file"], absent=[out])


@case("out-missing-folder", "output", "analyze", "--json into a folder that doesn't exist")
def _(ctx):
    out = os.path.join(ctx.tmp, "no", "such", "a.json")
    argv, _ = analyze(ctx, good_song(ctx), out=out)
    return Expect(argv, IO_ERROR, [r"a\.json: cannot create output file: No such file"], absent=[out])


@case("out-full-disk", "output", "analyze", "--mel onto a full disk (256 KiB tmpfs)")
def _(ctx):
    d = full_dir(ctx, "analyze")
    song = good_song(ctx, "long.wav", seconds=30.0)
    if d is None:
        argv, _ = analyze(ctx, song, extra=["--mel", "/dev/full"])
        return Expect(argv, IO_ERROR, [r"/dev/full"], note="no tmpfs: /dev/full")
    out, mel = os.path.join(d, "a.json"), os.path.join(d, "mel.npy")
    argv, _ = analyze(ctx, song, out=out, extra=["--mel", mel])
    return Expect(argv, IO_ERROR, [r"mel\.npy: write failed: No space left on device"], absent=[out, mel], no_tmp=[d])


@case("out-full-disk-tensors", "output", "infer", "tensor outputs onto a full disk (64 KiB tmpfs)")
def _(ctx):
    d = full_dir(ctx, "infer", kib=64)
    if d is None:
        argv, out = infer_tensor(ctx, model(ctx), good_tensor(ctx, 8), out_dir="/dev/full")
        return Expect(argv, IO_ERROR, [r"/dev/full"], note="no tmpfs: /dev/full")
    argv, out = infer_tensor(ctx, model(ctx), good_tensor(ctx, 8), out_dir=d)
    return Expect(argv, IO_ERROR, [r"No space left on device"], absent=outputs_of(d, TENSOR_OUTPUTS), no_tmp=[d])


@case("out-full-disk-choreography", "output", "infer", "choreography onto a full disk (8 KiB tmpfs)")
def _(ctx):
    d = full_dir(ctx, "choreo", kib=8)
    if d is None:
        return Expect([ctx.tool("infer"), "--help"], OK, note="skipped: no tmpfs")
    argv, out = infer_audio(ctx, [good_song(ctx)], out_dir=d, extra=["--html", os.path.join(d, "v.html")])
    return Expect(argv, PARTIAL, [r"m2d-infer: .*v\.html: write failed: No space left on device"],
                  absent=outputs_of(d, ["good.json", "v.html"]), no_tmp=[d], prefix=False)


@case("batch-one-bad-song", "output", "infer", "good, empty, NaN, good songs in one batch")
def _(ctx):
    a = good_song(ctx, "first.wav")
    b = write(ctx.path("songs", "broken.wav"), b"")
    x = tone(3.0, 22050)
    x[10, 0] = np.nan
    c = ctx.path("songs", "nansong.wav")
    write_wav(c, x, 22050, fmt="float")
    e = good_song(ctx, "last.wav")
    argv, out = infer_audio(ctx, [a, b, c, e])
    return Expect(argv, PARTIAL, [r"m2d-infer: .*broken\.wav", r"m2d-infer: .*nansong\.wav"],
                  present=outputs_of(out, ["first.json", "last.json"]),
                  absent=outputs_of(out, ["broken.json", "nansong.json"]), no_tmp=[out], prefix=False)


@case("batch-analyze-nothing-left", "output", "analyze", "a failing --mel leaves neither mel nor json")
def _(ctx):
    os.makedirs(ctx.out(), exist_ok=True)
    out = ctx.out("a.json")
    argv, _ = analyze(ctx, ctx.path("a", "nope2.wav"), out=out, extra=["--mel", ctx.out("m.npy")])
    return Expect(argv, IO_ERROR, [r"nope2\.wav"], absent=[out, ctx.out("m.npy")],
                  no_tmp=[os.path.dirname(out)])
