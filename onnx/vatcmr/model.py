"""VAT-CMR networks: image ResNet encoders, audio 1D-CNN, attention fusion, projector.

Encoders map a preprocessed tensor to a 200-d feature (the "last hidden layer"
of the paper). A per-modality linear head (200 -> the training objects) carries the
cross-entropy loss of the dominant modality; the joint head classifies the
concatenation [query feature, fused feature] (the conventional alternative).
Fusion: F = 1/2 (MHA(Q_a, K_b, V_b) + MHA(Q_b, K_a, V_a)), one shared
nn.MultiheadAttention with 8 heads over one token per modality, as in the
reference implementation. Projector: the reference EmbeddingNet
(200-1024-512-256-200, ReLU) followed by L2 normalisation.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from .constants import ATTENTION_HEADS, EMBEDDING_DIM, FEATURE_DIM, NUM_CLASSES


# ----------------------------------------------------------------- image encoders
# kind -> ((stem kernel, stem stride, stem channels), ((block width, block stride), ...))
IMAGE_BACKBONES = {
    "small": ((3, 2, 16), ((16, 1), (32, 2), (48, 2), (64, 2))),
    # amendment 13's candidates for tract (benches/README.md): a 4x4/4 patch stem and wider blocks,
    # the same 12 M multiply-adds as `small` in `patch`, three stages in `patch3`
    "patch": ((4, 4, 32), ((32, 1), (64, 2), (96, 2), (128, 2))),
    "patch3": ((4, 4, 48), ((64, 2), (96, 2), (128, 2))),
}


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, cin, cout, stride):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        idt = x if self.down is None else self.down(x)
        y = F.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return F.relu(y + idt)


class Bottleneck(nn.Module):
    expansion = 4

    def __init__(self, cin, width, stride):
        super().__init__()
        cout = width * 4
        self.conv1 = nn.Conv2d(cin, width, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(width, width, 3, stride, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = nn.Conv2d(width, cout, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(cout)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        idt = x if self.down is None else self.down(x)
        y = F.relu(self.bn1(self.conv1(x)))
        y = F.relu(self.bn2(self.conv2(y)))
        y = self.bn3(self.conv3(y))
        return F.relu(y + idt)


class ResNetEncoder(nn.Module):
    """ResNet backbone + global average pool + fc to the 200-d feature."""

    def __init__(self, kind: str = "small", out_dim: int = FEATURE_DIM):
        super().__init__()
        if kind == "resnet50":
            # torchvision-style ResNet-50 (no pretrained weights are available offline)
            self.stem = nn.Sequential(nn.Conv2d(3, 64, 7, 2, 3, bias=False), nn.BatchNorm2d(64),
                                      nn.ReLU(inplace=True), nn.MaxPool2d(3, 2, 1))
            layers, cin = [], 64
            for width, n, stride in ((64, 3, 1), (128, 4, 2), (256, 6, 2), (512, 3, 2)):
                blocks = []
                for i in range(n):
                    blocks.append(Bottleneck(cin, width, stride if i == 0 else 1))
                    cin = width * 4
                layers.append(nn.Sequential(*blocks))
            feat = 2048
        elif kind in IMAGE_BACKBONES:
            # one BasicBlock per stage after a stem: `small` is the robot preset's (3x3/2 stem, 64 px -> 4x4);
            # the `patch` kinds are the runtime candidates of amendment 13 (a k x k / k patch stem, wider blocks)
            (k, stride0, c0), stages = IMAGE_BACKBONES[kind]
            pad = 0 if k == stride0 else k // 2   # a patch stem (kernel = stride) is unpadded
            self.stem = nn.Sequential(nn.Conv2d(3, c0, k, stride0, pad, bias=False), nn.BatchNorm2d(c0),
                                      nn.ReLU(inplace=True))
            layers, cin = [], c0
            for width, stride in stages:
                layers.append(BasicBlock(cin, width, stride))
                cin = width
            feat = cin
        else:
            raise ValueError(f"unknown backbone {kind!r}")
        self.layers = nn.Sequential(*layers)
        self.fc = nn.Linear(feat, out_dim)

    def forward(self, x):
        x = self.layers(self.stem(x))
        x = torch.flatten(F.adaptive_avg_pool2d(x, 1), 1)
        return self.fc(x)


# ----------------------------------------------------------------- audio encoder
class LogSpectrum(nn.Module):
    """A fixed short-time spectrum as one strided convolution of the raw waveform:
    Hann-windowed cosine and sine kernels at `bands` log-spaced frequencies
    (`f_lo`..`f_hi`, about 6% apart), giving the log power per band and frame
    minus its mean over the clip (the strike's force and the microphone's gain
    scale a clip, the object does not). A kernel as long as `n_fft` resolves
    partials some 43 Hz apart at 44.1 kHz, which the learned first layer of
    `small` (64 taps) cannot. Exports to Conv, Slice, Mul, Add, Log, ReduceMean."""

    def __init__(self, sample_rate_hz: int, n_fft: int = 1024, hop: int = 256, bands: int = 96,
                 f_lo: float = 60.0, f_hi: float = 16000.0):
        super().__init__()
        t = torch.arange(n_fft, dtype=torch.float64)
        window = 0.5 - 0.5 * torch.cos(2 * torch.pi * t / n_fft)
        freqs = f_lo * (f_hi / f_lo) ** (torch.arange(bands, dtype=torch.float64) / (bands - 1))
        phase = 2 * torch.pi * freqs[:, None] * t[None, :] / sample_rate_hz
        kernel = torch.cat([window * torch.cos(phase), window * torch.sin(phase)]) / window.sum()
        self.register_buffer("kernel", kernel.float().unsqueeze(1))     # [2 bands, 1, n_fft]
        self.hop, self.bands = hop, bands

    def forward(self, x):
        y = F.conv1d(x, self.kernel, stride=self.hop)                   # [B, 2 bands, frames]
        re, im = y[:, :self.bands], y[:, self.bands:]
        lp = torch.log(re * re + im * im + 1e-10)
        return lp - lp.mean(dim=(1, 2), keepdim=True)


class AudioEncoder(nn.Module):
    """1D-CNN on the raw waveform: three conv layers, pooling, a fully connected layer
    (`spectral`: a fixed log-spectrum layer, then two learned conv layers)."""

    def __init__(self, kind: str = "small", out_dim: int = FEATURE_DIM, sample_rate_hz: int = 44100):
        super().__init__()
        if kind == "spectral":
            front = LogSpectrum(sample_rate_hz)
            self.convs = nn.Sequential(
                front, nn.BatchNorm1d(front.bands),
                nn.Conv1d(front.bands, 128, 5, 2, bias=False), nn.BatchNorm1d(128), nn.ReLU(inplace=True),
                nn.Conv1d(128, 128, 5, 2, bias=False), nn.BatchNorm1d(128), nn.ReLU(inplace=True))
            self.bins = 8
            self.fc = nn.Linear(128 * self.bins, out_dim)
            return
        if kind == "reference":
            # the reference implementation's branch (64/128/256 channels, kernel 5, stride 2)
            spec, bn, pool = ((1, 64, 5, 2), (64, 128, 5, 2), (128, 256, 5, 2)), False, 1
        elif kind == "small":
            # large strides on the 44.1 kHz waveform keep it to ~14 M MACs per second of audio
            spec, bn, pool = ((1, 16, 64, 16), (16, 32, 16, 4), (32, 64, 8, 2)), True, 8
        else:
            raise ValueError(f"unknown audio net {kind!r}")
        convs = []
        for cin, cout, k, s in spec:
            convs.append(nn.Conv1d(cin, cout, k, s, bias=not bn))
            if bn:
                convs.append(nn.BatchNorm1d(cout))
            convs.append(nn.ReLU(inplace=True))
        self.convs = nn.Sequential(*convs)
        self.bins = pool
        self.fc = nn.Linear(spec[-1][1] * pool, out_dim)

    def forward(self, x):
        x = self.convs(x)
        if self.bins == 1:
            x = x.mean(dim=2)
        else:
            # average over `bins` equal time segments (the tail that does not fill a
            # segment is dropped); fixed shapes, so this exports to Slice + Reshape + Mean
            n, c, length = x.shape
            seg = length // self.bins
            x = x[:, :, :seg * self.bins].reshape(n, c, self.bins, seg).mean(dim=3)
        return self.fc(torch.flatten(x, 1))


def make_encoder(modality: str, preset) -> nn.Module:
    if modality == "audio":
        return AudioEncoder(preset.audio_net, sample_rate_hz=preset.sample_rate_hz)
    return ResNetEncoder(preset.backbone)


# ----------------------------------------------------------------- fusion
class AttentionFusion(nn.Module):
    """F = 1/2 (MHA(Q_a, K_b, V_b) + MHA(Q_b, K_a, V_a)), one token per modality."""

    def __init__(self, dim: int = FEATURE_DIM, heads: int = ATTENTION_HEADS):
        super().__init__()
        self.attention = nn.MultiheadAttention(embed_dim=dim, num_heads=heads, batch_first=True)

    def forward(self, a, b):
        a3, b3 = a.unsqueeze(1), b.unsqueeze(1)          # [B, 1, D]
        f1, _ = self.attention(a3, b3, b3, need_weights=False)
        f2, _ = self.attention(b3, a3, a3, need_weights=False)
        return ((f1 + f2) / 2).squeeze(1)


class ConcatFusion(nn.Module):
    """Ablation: concatenation [a, b] followed by a linear map back to 200-d."""

    def __init__(self, dim: int = FEATURE_DIM):
        super().__init__()
        self.fc = nn.Linear(2 * dim, dim)

    def forward(self, a, b):
        return self.fc(torch.cat([a, b], dim=1))


class TokenAttentionFusion(nn.Module):
    """The paper's fusion over token sequences: a [B, Ta, D] and b [B, Tb, D]
    (encoder_tokens), F = 1/2 (mean_t MHA(a, b, b) + mean_t MHA(b, a, a)).
    With Tb > 1 the softmax weights are not all 1, so unlike AttentionFusion
    (one token each: weight exactly 1, F a function of a + b) the Q/K weights
    take part."""

    def __init__(self, dim: int = FEATURE_DIM, heads: int = ATTENTION_HEADS):
        super().__init__()
        self.attention = nn.MultiheadAttention(embed_dim=dim, num_heads=heads, batch_first=True)

    def forward(self, a, b):
        f1, _ = self.attention(a, b, b, need_weights=False)
        f2, _ = self.attention(b, a, a, need_weights=False)
        return (f1.mean(1) + f2.mean(1)) / 2


def encoder_tokens(encoder: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """[B, T, 200] tokens of an encoder whose mean over T is exactly encoder(x):
    an image encoder's tokens are its last feature map's spatial positions, an
    audio encoder's its time segments, each through the encoder's final linear
    layer (for audio, that layer's slice for the segment, scaled by the segment
    count, so that the bias is counted once)."""
    if isinstance(encoder, ResNetEncoder):
        h = encoder.layers(encoder.stem(x))                     # [B, C, H, W]
        return encoder.fc(h.flatten(2).transpose(1, 2))         # [B, HW, 200]
    if isinstance(encoder, AudioEncoder) and encoder.bins > 1:
        h = encoder.convs(x)
        n, c, length = h.shape
        seg = length // encoder.bins
        h = h[:, :, :seg * encoder.bins].reshape(n, c, encoder.bins, seg).mean(dim=3)   # [B, C, bins]
        w = encoder.fc.weight.view(encoder.fc.out_features, c, encoder.bins)
        return encoder.bins * torch.einsum("ncb,ocb->nbo", h, w) + encoder.fc.bias
    raise ValueError(f"no token sequence for {type(encoder).__name__}")


def make_fusion(kind: str = "attention") -> nn.Module:
    if kind == "attention":
        return AttentionFusion()
    if kind == "tokens":
        return TokenAttentionFusion()
    if kind == "concat":
        return ConcatFusion()
    raise ValueError(f"unknown fusion {kind!r}")


# ----------------------------------------------------------------- projector
class Projector(nn.Module):
    """Triplet-stage embedding net (reference EmbeddingNet), L2-normalised output."""

    def __init__(self, dim: int = FEATURE_DIM, out: int = EMBEDDING_DIM):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(dim, 1024), nn.ReLU(), nn.Linear(1024, 512), nn.ReLU(),
                                 nn.Linear(512, 256), nn.ReLU(), nn.Linear(256, out))

    def forward(self, x):
        y = self.net(x)
        # explicit normalisation (exports to plain ONNX ops)
        return y / torch.sqrt(torch.clamp((y * y).sum(dim=1, keepdim=True), min=1e-24))


class Classifier(nn.Module):
    """Linear heads for the cross-entropy stage (per modality, and the joint head),
    over the training catalogue's objects (NUM_CLASSES for the paper's)."""

    def __init__(self, num_classes: int = NUM_CLASSES):
        super().__init__()
        self.heads = nn.ModuleDict({m: nn.Linear(FEATURE_DIM, num_classes) for m in ("vision", "touch", "audio")})
        self.joint = nn.Linear(2 * FEATURE_DIM, num_classes)
