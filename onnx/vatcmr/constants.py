"""Project-wide constants: modalities, configurations, presets.

Everything that the ONNX bundle contract names (modality order, configuration
spelling, feature sizes) is defined here once.
"""
from __future__ import annotations

from dataclasses import dataclass, asdict

NUM_CLASSES = 20
FEATURE_DIM = 200
EMBEDDING_DIM = 200
ATTENTION_HEADS = 8
TRIPLET_MARGIN = 0.5

# Canonical modality order used for pair names and fusion inputs.
MODALITIES = ("vision", "touch", "audio")
SPLITS = ("train", "val", "test")


def side_name(mods) -> str:
    """Canonical name of one side of a configuration ("vision", "touch+audio")."""
    mods = sorted(set(mods), key=MODALITIES.index)
    return "+".join(mods)


def parse_side(name: str) -> tuple:
    parts = tuple(name.split("+"))
    for p in parts:
        if p not in MODALITIES:
            raise ValueError(f"unknown modality {p!r} in {name!r}")
    if side_name(parts) != name:
        raise ValueError(f"non-canonical side name {name!r}")
    return parts


def config_name(query, retrieval) -> str:
    return f"{side_name(query)}->{side_name(retrieval)}"


def parse_config(name: str):
    q, sep, r = name.partition("->")
    if not sep:
        raise ValueError(f"configuration {name!r} lacks '->'")
    return parse_side(q), parse_side(r)


# The twelve configurations of the paper, in Table I order.
CONFIGURATIONS = (
    "vision->touch", "vision->audio", "vision->touch+audio",
    "touch->vision", "touch->audio", "touch->vision+audio",
    "audio->vision", "audio->touch", "audio->vision+touch",
    "vision+touch->audio", "vision+audio->touch", "touch+audio->vision",
)

# One bundle per fused pair. A bundle whose pair is (x, y) and whose third
# modality is q serves q->x, q->y, q->x+y and x+y->q (4 x 3 = 12).
BUNDLE_PAIRS = {
    "vt": ("vision", "touch"),   # query modality audio
    "va": ("vision", "audio"),   # query modality touch
    "ta": ("touch", "audio"),    # query modality vision
}


def third_modality(pair) -> str:
    (q,) = [m for m in MODALITIES if m not in pair]
    return q


def bundle_configurations(pair) -> list:
    q = third_modality(pair)
    x, y = pair
    return [config_name([q], [x]), config_name([q], [y]),
            config_name([q], pair), config_name(pair, [q])]


@dataclass(frozen=True)
class Preset:
    name: str
    image_size: int
    sample_rate_hz: int
    window_samples: int
    backbone: str          # "resnet50" | "small" | "patch" | "patch3"
    audio_net: str         # "reference" | "small" | "spectral"
    batch_size: int        # cross-entropy batch size

    def to_json(self):
        return asdict(self)


PRESETS = {
    # The paper: ResNet-50 at 246 px, the reference implementation's audio 1D-CNN, batch 5.
    "paper": Preset("paper", 246, 44100, 44100, "resnet50", "reference", 5),
    # Robot CPU preset: small ResNet (4 stages of BasicBlocks, width 16-64) at 64 px.
    "robot": Preset("robot", 64, 44100, 44100, "small", "small", 32),
    # The robot preset with the `spectral` audio encoder (a fixed log-spectrum
    # layer under two learned conv layers): amendment 9's candidate, onnx/README.md.
    "robot-spectral": Preset("robot-spectral", 64, 44100, 44100, "small", "spectral", 32),
    # The robot preset with amendment 13's runtime candidate for vision and touch: a 4x4/4 patch stem
    # and three wider stages (vatcmr.model.IMAGE_BACKBONES), half of `small`'s time in tract.
    "robot-patch3": Preset("robot-patch3", 64, 44100, 44100, "patch3", "small", 32),
}
