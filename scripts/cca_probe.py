#!/usr/bin/env python3
"""Quick CCA difficulty probe on (part of) a generated dataset: the first PER
samples of each object in one split, a random quarter of them as queries and
the rest as the gallery, CCA between every two single modalities with the
baselines' CCA (`vatcmr_train.baselines.run_cca`, on the baselines' PCA
features), and each modality's own nearest-neighbour MAP@5.

Features are cheap ones read straight from the files (24x24 pixels for
images, a 256-band log spectrum for audio), so no tensor cache is built.

Needs the onnx/ packages importable: `pip install -e onnx` (pyproject.toml),
or run it as `PYTHONPATH=onnx python scripts/cca_probe.py DIR [SPLIT] [PER]`.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from vatcmr.constants import MODALITIES, config_name
from vatcmr.data import load_image, read_wav
from vatcmr.metrics import retrieval_map
from vatcmr_train.baselines import pca_features, run_cca


def image_features(path) -> np.ndarray:
    return load_image(path, 24).astype(np.float32).ravel() / 255


def audio_features(path) -> np.ndarray:
    x, _ = read_wav(path)
    x = x[:16384]
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    bins = np.array_split(spec[: len(spec) // 2], 256)
    return np.log1p(np.array([b.mean() for b in bins]) * 100)


def read_split(root: Path, split: str, per: int):
    """Features of the first `per` complete samples of each object, and their labels."""
    X = {m: [] for m in MODALITIES}
    y = []
    for label, obj in enumerate(sorted(p.name for p in (root / "vision" / split).iterdir())):
        for i in range(per):
            files = {m: root / m / split / obj / f"{i}.{'wav' if m == 'audio' else 'png'}" for m in MODALITIES}
            if not all(f.is_file() and f.stat().st_size > 0 for f in files.values()):
                break
            for m in ("vision", "touch"):
                X[m].append(image_features(files[m]))
            X["audio"].append(audio_features(files["audio"]))
            y.append(label)
    return {m: np.array(v) for m, v in X.items()}, np.array(y)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    root = Path(argv[0])
    split = argv[1] if len(argv) > 1 else "train"
    per = int(argv[2]) if len(argv) > 2 else 60
    X, y = read_split(root, split, per)
    print("samples", len(y), "per object", np.bincount(y))
    idx = np.random.default_rng(0).permutation(len(y))
    q, g = idx[: len(y) // 4], idx[len(y) // 4:]
    # run_cca's protocol: test-split queries against the train-split gallery.
    raw = {"train": {m: X[m][g] for m in MODALITIES}, "test": {m: X[m][q] for m in MODALITIES}}
    labels = {"train": y[g], "test": y[q]}
    feats = pca_features(raw, dims=64)
    configs = [config_name((a,), (b,)) for a in MODALITIES for b in MODALITIES if a != b]
    run_cca(feats, labels, configs=configs, n_components=16)
    # within-modality nearest neighbour (how separable each modality is on its own)
    for m in MODALITIES:
        m5, _ = retrieval_map(feats["test"][m], labels["test"], feats["train"][m], labels["train"])
        print(f"{m}->{m} (PCA) MAP@5 {m5:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
