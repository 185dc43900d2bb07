"""Shared helpers: run directories, logging, atomic checkpoints, encoders and their features."""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import torch

from .config import current


def run_dir(name_or_path) -> Path:
    """A run's directory (created): a bare name lives under the runs root (config: VAT_CMR_RUNS)."""
    p = Path(name_or_path)
    if not p.is_absolute() and "/" not in str(name_or_path):
        p = current().runs / name_or_path
    p.mkdir(parents=True, exist_ok=True)
    return p


class Logger:
    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def __call__(self, *msg):
        line = time.strftime("%H:%M:%S ") + " ".join(str(m) for m in msg)
        print(line, flush=True)
        with open(self.path, "a") as f:
            f.write(line + "\n")


def sha256_file(p) -> str:
    import hashlib
    h = hashlib.sha256()
    with open(p, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def save_atomic(obj, path: Path):
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def write_json(path: Path, obj):
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1))
    os.replace(tmp, path)


def set_threads(n=None):
    """torch's threads: n, else the configuration's (VAT_CMR_THREADS, default 1)."""
    n = n or current().threads
    torch.set_num_threads(n)


@torch.no_grad()
def extract_features(encoder, tensors, split_t, modality, batch=256):
    encoder.eval()
    out = []
    for s in range(0, split_t.n, batch):
        idx = np.arange(s, min(s + batch, split_t.n))
        x = tensors.batch(split_t, idx, (modality,))[modality]
        out.append(encoder(x).numpy())
    return np.concatenate(out).astype(np.float32)


def load_features(path):
    """{split: {modality: [N, 200]}} from a features .npz (keys "<split>_<modality>")."""
    from vatcmr.constants import MODALITIES
    z = np.load(path)
    return {s: {m: z[f"{s}_{m}"] for m in MODALITIES} for s in ("train", "val", "test")}


def save_features(path, feats):
    np.savez(path, **{f"{s}_{m}": v for s, d in feats.items() for m, v in d.items()})


def load_encoders(rd, set_name, preset):
    """{modality: encoder} (eval mode) from a run's encoders_<set_name>.pt."""
    from vatcmr.constants import MODALITIES
    from vatcmr.model import make_encoder
    state = torch.load(Path(rd) / f"encoders_{set_name}.pt", weights_only=False)
    out = {}
    for m in MODALITIES:
        e = make_encoder(m, preset)
        e.load_state_dict(state[m])
        out[m] = e.eval()
    return out
