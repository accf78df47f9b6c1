#!/usr/bin/python3
"""tools/m2dw.py and tools/convert.py: the NumPy reader/writer against libxxhash, the PyTorch
oracle's names (tools/m2d_torch.py) and itself; .pt -> .m2dw -> .pt keeps the model's outputs.

    /usr/bin/python3 tests/weights/test_m2dw.py            # fast cases
    M2D_SLOW=1 /usr/bin/python3 tests/weights/test_m2dw.py # also the paper-size random model
"""
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import convert  # noqa: E402
import m2dw  # noqa: E402

try:
    import torch
    import m2d_torch
except ImportError:  # the oracle needs torch; the format tests do not
    torch = None

PAPER_PARAMETERS = {"encoder": 24_550_848, "decoder_mel": 12_169_857, "decoder_melody": 873_473,
                    "decoder_rhythm": 873_473, "predictor": 4_037_757}


class Format(unittest.TestCase):
    def test_xxh64_python_matches_libxxhash(self):
        self.assertIsNotNone(m2dw._LIBXXHASH, "libxxhash.so.0 not found (apt-get install libxxhash0)")
        rng = np.random.default_rng(0)
        for n in list(range(0, 70)) + [255, 1000, 4099]:
            data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
            for seed in (0, 1, 2**63 + 5):
                self.assertEqual(m2dw.xxh64_python(data, seed), m2dw.xxh64(data, seed), (n, seed))
        # the published test vector of the empty input
        self.assertEqual(m2dw.xxh64_python(b"", 0), 0xEF46DB3751D8E999)

    def test_parameter_counts_paper(self):
        for net, n in PAPER_PARAMETERS.items():
            self.assertEqual(m2dw.parameter_count(m2dw.PAPER_ARCH, net), n, net)

    def test_bf16_round_to_nearest_even(self):
        x = np.array([1.0, 1.0 + 2**-8, 1.0 + 3 * 2**-8, -2.5, np.inf, np.nan], dtype=np.float32)
        h = m2dw.f32_to_bf16_bits(x)
        self.assertEqual(list(h[:5]), [0x3F80, 0x3F80, 0x3F82, 0xC020, 0x7F80])
        self.assertTrue(np.isnan(m2dw.bf16_bits_to_f32(h[5:]))[0])

    def test_round_trip_and_refusals(self):
        model = convert.random_model(4, m2dw.small_arch(5), True, True, m2dw.F16)
        model.metadata["vendor.x"] = (m2dw.T_ARRAY, (m2dw.T_BOOL, [True, False]))
        data = m2dw.serialize(model)
        back = m2dw.parse(data)
        self.assertEqual(back.arch, model.arch)
        self.assertEqual(back.metadata["vendor.x"], (m2dw.T_ARRAY, (m2dw.T_BOOL, [True, False])))
        self.assertEqual(m2dw.serialize(back), data)
        for name, t in model.tensors.items():
            want = t.astype(np.float16).astype(np.float32) if model.dtypes[name] == m2dw.F16 else t
            np.testing.assert_array_equal(back.tensors[name], want, err_msg=name)
        data_offset = int.from_bytes(data[32:40], "little")
        for cut in list(range(0, data_offset + 1, 7)) + [len(data) - 1]:
            with self.assertRaises(m2dw.M2dwError, msg=f"truncated at {cut}"):
                m2dw.parse(data[:cut], "t.m2dw")
        for off in range(0, data_offset, 5):
            b = bytearray(data)
            b[off] ^= 0xFF
            with self.assertRaises(m2dw.M2dwError, msg=f"flipped at {off}"):
                m2dw.parse(bytes(b), "t.m2dw")
        bad = m2dw.Model(model.arch, model.metadata, dict(model.tensors), model.dtypes)
        bad.tensors["encoder.conv1.weight"] = np.zeros((8, 3, 7, 7), np.float32)
        with self.assertRaisesRegex(m2dw.M2dwError, r"tensor 'encoder.conv1.weight': shape \[8, 3, 7, 7\], expected \[8, 1, 7, 7\]"):
            m2dw.serialize(bad)
        del bad.tensors["encoder.conv1.weight"]
        with self.assertRaisesRegex(m2dw.M2dwError, "'encoder.conv1.weight' is missing"):
            m2dw.serialize(bad)

    def test_random_is_deterministic_and_bn_is_not_trivial(self):
        a = m2dw.serialize(convert.random_model(7, m2dw.small_arch(4), False, False, m2dw.F32))
        b = m2dw.serialize(convert.random_model(7, m2dw.small_arch(4), False, False, m2dw.F32))
        c = m2dw.serialize(convert.random_model(8, m2dw.small_arch(4), False, False, m2dw.F32))
        self.assertEqual(a, b)
        self.assertNotEqual(a, c)
        m = m2dw.parse(a)
        var = m.tensors["encoder.bn1.running_var"]
        self.assertTrue(np.all((var >= 0.5) & (var <= 1.5)))
        self.assertGreater(np.abs(m.tensors["encoder.bn1.running_mean"]).max(), 0)


@unittest.skipIf(torch is None, "torch is not installed")
class Torch(unittest.TestCase):
    def test_names_and_shapes_equal_the_oracle(self):
        for arch in (dict(m2dw.PAPER_ARCH), m2dw.small_arch(7),
                     dict(m2dw.small_arch(3), has_decoder_mel=False, has_decoder_rhythm=False, resatt_blocks=1)):
            sd = m2d_torch.M2D(m2d_torch.M2DConfig.from_dict(arch)).state_dict()
            got = [(n, tuple(t.shape)) for n, t in sd.items() if not n.endswith("num_batches_tracked")]
            self.assertEqual(got, m2dw.expected_tensors(arch))
            counts = m2d_torch.M2D(m2d_torch.M2DConfig.from_dict(arch)).parameter_counts()
            for net, n in counts.items():
                self.assertEqual(m2dw.parameter_count(arch, net), n, net)

    def _forward(self, net, x):
        with torch.no_grad():
            return net.eval()(x)

    def test_pt_to_m2dw_to_pt_keeps_the_outputs(self):
        cfg = m2d_torch.M2DConfig.small(6)
        cfg.resatt_shortcut = False
        net = m2d_torch.M2D(cfg).randomize_(3)
        x = torch.rand(2, 1, 128, 128) * 2 - 1
        ref = self._forward(net, x)
        with tempfile.TemporaryDirectory() as d:
            plain, full = os.path.join(d, "plain.pt"), os.path.join(d, "full.pt")
            torch.save(net.state_dict(), plain)
            trans = np.full((6, 6), 1 / 6, np.float32)
            torch.save({"config": cfg.to_dict(), "state_dict": net.state_dict(), "transition": torch.from_numpy(trans),
                        "metadata": {"m2d.frontend.fmin": 25.0, "m2d.model.dance_ids": [f"x{i}" for i in range(6)],
                                     "vendor.epoch": 12}}, full)
            script = os.path.join(ROOT, "tools", "convert.py")
            # plain state_dict: shapes give everything but resatt_shortcut, which the dict form carries
            subprocess.run([sys.executable, script, plain, os.path.join(d, "plain.m2dw")], check=True, capture_output=True)
            self.assertTrue(m2dw.read(os.path.join(d, "plain.m2dw")).arch["resatt_shortcut"])
            subprocess.run([sys.executable, script, full, os.path.join(d, "full.m2dw")], check=True, capture_output=True)
            m = m2dw.read(os.path.join(d, "full.m2dw"))
            self.assertFalse(m.arch["resatt_shortcut"])
            self.assertEqual(m.metadata["m2d.frontend.fmin"], (m2dw.T_F64, 25.0))
            self.assertEqual(m.metadata["vendor.epoch"], (m2dw.T_I64, 12))
            np.testing.assert_array_equal(m.tensors["transition"], trans)
            subprocess.run([sys.executable, script, "--to-torch", os.path.join(d, "full.m2dw"), os.path.join(d, "back.pt")],
                           check=True, capture_output=True)
            ckpt = torch.load(os.path.join(d, "back.pt"))
            back = m2d_torch.M2D(m2d_torch.M2DConfig.from_dict(ckpt["config"]))
            back.load_state_dict(ckpt["state_dict"])  # strict: every name, num_batches_tracked included
            self.assertEqual(ckpt["metadata"]["m2d.model.dance_ids"][5], "x5")
            out = self._forward(back, x)
            for k in ref:
                self.assertTrue(torch.equal(ref[k], out[k]), k)
            # a wrong shape is refused by name, with the tool's exit code
            sd = net.state_dict()
            sd["predictor.output.bias"] = torch.zeros(7)
            torch.save(sd, os.path.join(d, "bad.pt"))
            r = subprocess.run([sys.executable, script, os.path.join(d, "bad.pt"), os.path.join(d, "bad.m2dw")],
                               capture_output=True, text=True)
            self.assertEqual(r.returncode, 3)
            self.assertIn("predictor.output.bias", r.stderr)
            self.assertFalse(os.path.exists(os.path.join(d, "bad.m2dw")))

    @unittest.skipUnless(os.environ.get("M2D_SLOW"), "paper-size model: set M2D_SLOW=1")
    def test_random_paper_model_keeps_activations_order_one(self):
        arch = dict(m2dw.PAPER_ARCH)
        m = convert.random_model(1, arch, False, False, m2dw.F32)
        net = m2d_torch.M2D(m2d_torch.M2DConfig.from_dict(arch))
        sd = net.state_dict()
        sd.update({n: torch.from_numpy(t) for n, t in m.tensors.items()})
        net.load_state_dict(sd)
        stds = []
        for stage in net.encoder.stages:
            for blk in stage:
                blk.register_forward_hook(lambda mod, i, o: stds.append(o.std().item()))
        out = self._forward(net, torch.rand(2, 1, 128, 128, generator=torch.Generator().manual_seed(0)) * 2 - 1)
        self.assertEqual(len(stds), 16)
        for i, s in enumerate(stds):
            self.assertTrue(0.3 < s < 3.0, f"bottleneck {i}: output std {s}")
        self.assertLess(out["u"].std().item(), 10)


if __name__ == "__main__":
    unittest.main()
