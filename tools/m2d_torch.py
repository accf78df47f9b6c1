#!/usr/bin/python3
"""The m2d graph in PyTorch: the test oracle of nets/ and the source of the weight file's names.

`M2D(config)` is SPEC §2 layer for layer; its `state_dict()` names and shapes are exactly the
tensor names of docs/tensor_names.md (plus torch's `num_batches_tracked`, which the weight file
does not store). `forward(x)` takes `[N, 1, T=128, F=128]` (height = time, width = mel band) and
returns a dict with `logits, u, ft` and, for the decoders present, `mel, melody, rhythm`.

Written to export to ONNX opset 13 (issue 3): the width mean is `.mean(dim=3)`, not an adaptive
pool, and nothing depends on Python-side shapes.

    /usr/bin/python3 tools/m2d_torch.py            # parameter counts, checked against SPEC §2
"""
from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import torch
from torch import nn

BN_EPS = 1e-5  # SPEC §2: every BatchNorm, folded with this eps at load time by nets/bn_fold


@dataclass
class M2DConfig:
    """The architecture's sizes; field names are those of ArchConfig in nets/model_config.h."""
    base_width: int = 64
    blocks: List[int] = field(default_factory=lambda: [3, 4, 6, 3])
    expansion: int = 4
    embed_dim: int = 512
    predictor_hidden: int = 1024
    se_width: int = 16
    resatt_blocks: int = 3
    resatt_shortcut: bool = True
    num_classes: int = 1101
    has_decoder_mel: bool = True
    has_decoder_melody: bool = True
    has_decoder_rhythm: bool = True
    input_frames: int = 128
    input_bands: int = 128

    @staticmethod
    def paper() -> "M2DConfig":
        return M2DConfig()

    @staticmethod
    def small(k: int = 16) -> "M2DConfig":
        """docs/tensor_names.md "Small configuration"; same as small_model_config() in C++."""
        return M2DConfig(base_width=8, blocks=[1, 1, 1, 1], expansion=4, embed_dim=64,
                         predictor_hidden=128, se_width=8, resatt_blocks=3, num_classes=k)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["blocks"] = list(self.blocks)
        return d

    @staticmethod
    def from_dict(d: dict) -> "M2DConfig":
        names = {f.name for f in dataclasses.fields(M2DConfig)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"M2DConfig: unknown fields {unknown}")
        c = M2DConfig(**d)
        c.blocks = [int(b) for b in c.blocks]
        if len(c.blocks) != 4:
            raise ValueError(f"M2DConfig: blocks has {len(c.blocks)} entries, expected 4")
        return c

    def trunk_out(self) -> int:
        return self.base_width * 8 * self.expansion

    def mel_channels(self) -> List[int]:
        """D1's ConvTranspose2d outputs (the last one is the 1-channel image)."""
        e = self.embed_dim
        return [e, e, e // 2, e // 2, e // 4, e // 4, e // 8, 1]

    def seq_channels(self) -> List[int]:
        """D2/D3's ConvTranspose1d outputs."""
        e = self.embed_dim
        return [e, e // 2, e // 4, e // 8, e // 16]


# D1 layers after the channel widths: (kernel, stride, padding), SPEC §2.
MEL_GEOMETRY = [(4, 1, 0), (4, 2, 1), (4, 2, 1), (4, 2, 1), (3, 1, 1), (4, 2, 1), (3, 1, 1), (4, 2, 1)]


class Bottleneck(nn.Module):
    """torchvision ResNet "v1.5" bottleneck: the stride sits on the 3x3 conv."""

    def __init__(self, c_in: int, planes: int, expansion: int, stride: int, project: bool):
        super().__init__()
        c_out = planes * expansion
        self.conv1 = nn.Conv2d(c_in, planes, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes, eps=BN_EPS)
        self.conv2 = nn.Conv2d(planes, planes, 3, stride=stride, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes, eps=BN_EPS)
        self.conv3 = nn.Conv2d(planes, c_out, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(c_out, eps=BN_EPS)
        self.downsample: Optional[nn.Sequential] = None
        if project:
            self.downsample = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride=stride, bias=False),
                                            nn.BatchNorm2d(c_out, eps=BN_EPS))

    def forward(self, x):
        h = torch.relu(self.bn1(self.conv1(x)))
        h = torch.relu(self.bn2(self.conv2(h)))
        h = self.bn3(self.conv3(h))
        shortcut = x if self.downsample is None else self.downsample(x)
        return torch.relu(h + shortcut)


class Encoder(nn.Module):
    def __init__(self, c: M2DConfig):
        super().__init__()
        b = c.base_width
        self.conv1 = nn.Conv2d(1, b, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(b, eps=BN_EPS)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        stages = []
        c_in = b
        for s in range(4):
            planes = b * 2 ** s
            blocks = []
            for i in range(c.blocks[s]):
                stride = 2 if (s > 0 and i == 0) else 1
                # docs/tensor_names.md: block 0 of every stage projects (the shape changes
                # there for every expansion > 1; kept unconditional so the names never depend on it)
                blocks.append(Bottleneck(c_in, planes, c.expansion, stride, project=(i == 0)))
                c_in = planes * c.expansion
            stages.append(nn.Sequential(*blocks))
        self.stages = nn.ModuleList(stages)
        self.conv6 = nn.Conv2d(c.trunk_out(), c.embed_dim, 1, bias=True)

    def forward(self, x):
        h = self.maxpool(torch.relu(self.bn1(self.conv1(x))))
        for stage in self.stages:
            h = stage(h)
        h = self.conv6(h)       # [N, E, T/32, F/32]
        ft = h.mean(dim=3)      # [N, E, T/32]: the width (mel) mean keeps the time axis
        u = ft.mean(dim=2)      # [N, E]
        return ft, u


class MelDecoder(nn.Module):
    """D1: u as [N, E, 1, 1] -> [N, 1, 128, 128]."""

    def __init__(self, c: M2DConfig):
        super().__init__()
        chans = c.mel_channels()
        c_in = c.embed_dim
        deconvs = []
        for j, (c_out, (k, s, p)) in enumerate(zip(chans, MEL_GEOMETRY)):
            deconvs.append(nn.ConvTranspose2d(c_in, c_out, k, stride=s, padding=p, bias=(j == len(chans) - 1)))
            c_in = c_out
        self.deconvs = nn.ModuleList(deconvs)
        self.bns = nn.ModuleList([nn.BatchNorm2d(ch, eps=BN_EPS) for ch in chans[:-1]])

    def forward(self, u):
        h = u[:, :, None, None]
        for j, bn in enumerate(self.bns):
            h = torch.relu(bn(self.deconvs[j](h)))
        return self.deconvs[-1](h)


class SeqDecoder(nn.Module):
    """D2 / D3: ft [N, E, 4] -> [N, 1, 128]; D3 (sigmoid=True) ends with a sigmoid."""

    def __init__(self, c: M2DConfig, sigmoid: bool):
        super().__init__()
        c_in = c.embed_dim
        deconvs = []
        for c_out in c.seq_channels():
            deconvs.append(nn.ConvTranspose1d(c_in, c_out, 2, stride=2, bias=True))
            c_in = c_out
        self.deconvs = nn.ModuleList(deconvs)
        self.out = nn.Conv1d(c_in, 1, 1, bias=True)
        self.sigmoid = sigmoid

    def forward(self, ft):
        h = ft
        for d in self.deconvs:
            h = torch.relu(d(h))
        h = self.out(h)
        return torch.sigmoid(h) if self.sigmoid else h


class ResAtt(nn.Module):
    def __init__(self, c: M2DConfig):
        super().__init__()
        e, hid, s = c.embed_dim, c.predictor_hidden, c.se_width
        self.fc1 = nn.Linear(e, hid)
        self.bn1 = nn.BatchNorm1d(hid, eps=BN_EPS)
        self.fc2 = nn.Linear(hid, e)
        self.bn2 = nn.BatchNorm1d(e, eps=BN_EPS)
        self.se_down = nn.Linear(e, s)
        self.se_up = nn.Linear(s, e)
        self.shortcut = c.resatt_shortcut

    def forward(self, x):
        h = torch.relu(self.bn2(self.fc2(torch.relu(self.bn1(self.fc1(x))))))
        s = torch.sigmoid(self.se_up(torch.relu(self.se_down(h))))
        return x + h * s if self.shortcut else h * s


class Predictor(nn.Module):
    def __init__(self, c: M2DConfig):
        super().__init__()
        self.input = nn.Linear(c.embed_dim, c.embed_dim)
        self.blocks = nn.ModuleList([ResAtt(c) for _ in range(c.resatt_blocks)])
        self.output = nn.Linear(c.embed_dim, c.num_classes)

    def forward(self, u):
        h = self.input(u)
        for blk in self.blocks:
            h = blk(h)
        return self.output(h)


class M2D(nn.Module):
    """E, D1, D2, D3, P (SPEC §2). config=None is the paper configuration."""

    def __init__(self, config: Optional[M2DConfig] = None):
        super().__init__()
        self.config = config if config is not None else M2DConfig.paper()
        c = self.config
        self.encoder = Encoder(c)
        if c.has_decoder_mel:
            self.decoder_mel = MelDecoder(c)
        if c.has_decoder_melody:
            self.decoder_melody = SeqDecoder(c, sigmoid=False)
        if c.has_decoder_rhythm:
            self.decoder_rhythm = SeqDecoder(c, sigmoid=True)
        self.predictor = Predictor(c)

    def forward(self, x) -> Dict[str, torch.Tensor]:
        ft, u = self.encoder(x)
        out = {"logits": self.predictor(u), "u": u, "ft": ft}
        if self.config.has_decoder_mel:
            out["mel"] = self.decoder_mel(u)
        if self.config.has_decoder_melody:
            out["melody"] = self.decoder_melody(ft)
        if self.config.has_decoder_rhythm:
            out["rhythm"] = self.decoder_rhythm(ft)
        return out

    def parameter_counts(self) -> Dict[str, int]:
        """Trainable parameters per network (the names of parameter_count() in weight_file.h)."""
        counts = {}
        for net in ("encoder", "decoder_mel", "decoder_melody", "decoder_rhythm", "predictor"):
            if hasattr(self, net):
                counts[net] = sum(p.numel() for p in getattr(self, net).parameters())
        return counts

    @torch.no_grad()
    def randomize_(self, seed: int) -> "M2D":
        """Deterministic random weights *and* BN statistics (torch's defaults, mean 0 / var 1 /
        gamma 1 / beta 0, would leave BN folding untested). Scales keep activations O(1)
        through the paper's 16 bottlenecks so that relative errors stay meaningful."""
        g = torch.Generator().manual_seed(int(seed))

        def uniform(t, lo, hi):
            t.copy_(torch.rand(t.shape, generator=g, dtype=torch.float64).mul_(hi - lo).add_(lo).to(t.dtype))

        for name, m in self.named_modules():
            if isinstance(m, (nn.Conv1d, nn.Conv2d, nn.ConvTranspose1d, nn.ConvTranspose2d, nn.Linear)):
                w = m.weight
                if isinstance(m, (nn.ConvTranspose1d, nn.ConvTranspose2d)):
                    # each output pixel of a transposed conv sums c_in * (k/stride)^d taps
                    s = m.stride[0]
                    fan_in = w.shape[0] * max(1, (w[0, 0].numel()) // (s ** (w.dim() - 2)))
                else:
                    fan_in = w[0].numel()
                bound = (3.0 / fan_in) ** 0.5 * 1.4  # slightly above unit gain to offset ReLU
                uniform(w, -bound, bound)
                if m.bias is not None:
                    uniform(m.bias, -0.1, 0.1)
            elif isinstance(m, (nn.BatchNorm1d, nn.BatchNorm2d)):
                uniform(m.weight, 0.5, 1.5)
                uniform(m.bias, -0.2, 0.2)
                uniform(m.running_mean, -0.2, 0.2)
                uniform(m.running_var, 0.5, 2.0)
        # The last BN of each bottleneck small, as in "zero-init residual" training: keeps the
        # residual stream from growing geometrically through the deep trunk.
        for m in self.encoder.modules():
            if isinstance(m, Bottleneck):
                uniform(m.bn3.weight, 0.1, 0.3)
        return self


# SPEC §2 check figures, paper configuration (K = 1101).
PAPER_PARAMETERS = {
    "encoder": 24_550_848,
    "decoder_mel": 12_169_857,
    "decoder_melody": 873_473,
    "decoder_rhythm": 873_473,
    "predictor": 4_037_757,
}


def main() -> int:
    ok = True
    for label, cfg in (("paper", M2DConfig.paper()), ("small", M2DConfig.small())):
        counts = M2D(cfg).parameter_counts()
        print(f"{label} configuration:")
        for net, n in counts.items():
            line = f"  {net:15s} {n:12,d}"
            if label == "paper":
                want = PAPER_PARAMETERS[net]
                line += "  ok" if n == want else f"  MISMATCH: SPEC §2 says {want:,d}"
                ok &= n == want
            print(line)
        print(f"  {'total':15s} {sum(counts.values()):12,d}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
