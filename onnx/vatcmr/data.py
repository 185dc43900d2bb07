"""The preprocessing contract: a dataset directory's samples, decoded as the
ONNX bundles expect them (the Rust side implements the same).

Layout (docs/dataset.md): DIR/{vision,touch}/{split}/{object}/{index}.png,
DIR/audio/{split}/{object}/{index}.wav, DIR/samples.csv, DIR/manifest.json.

Images decoded to RGB, resized with PIL bilinear (whole image, no crop) to the
preset size, x = pixel/255, then (x - mean) / std per channel; audio mono S16 /
32768, resampled to the preset rate (scipy resample_poly) when the file rate
differs, the first N samples, zero-padded.

The training tensor cache (decoded arrays as memmaps) is
`vatcmr_train.tensors`; this package never imports the training one.
"""
from __future__ import annotations

import csv
import hashlib
import json
import wave
from dataclasses import dataclass
from math import gcd
from pathlib import Path

import numpy as np
from PIL import Image

from .constants import SPLITS


class DatasetError(Exception):
    """The dataset directory is missing, malformed or inconsistent."""


def manifest_sha256(data_dir) -> str:
    p = Path(data_dir) / "manifest.json"
    if not p.is_file():
        raise DatasetError(f"{p} not found")
    return hashlib.sha256(p.read_bytes()).hexdigest()


@dataclass
class Sample:
    split: str
    obj: str
    label: int
    index: int


def object_count(data_dir) -> int:
    """How many objects the dataset's manifest lists (20 for the paper catalogue)."""
    p = Path(data_dir) / "manifest.json"
    if not p.is_file():
        raise DatasetError(f"{p} not found")
    try:
        return len(json.loads(p.read_text())["objects"])
    except (ValueError, KeyError, TypeError) as e:
        raise DatasetError(f"{p}: no objects list ({e})") from e


def read_samples(data_dir) -> list:
    """The rows of samples.csv; labels are positions in the manifest's objects."""
    p = Path(data_dir) / "samples.csv"
    if not p.is_file():
        raise DatasetError(f"{p} not found")
    objects = object_count(data_dir)
    out = []
    with open(p, newline="") as f:
        reader = csv.DictReader(f)
        for col in ("split", "object", "label", "index"):
            if col not in (reader.fieldnames or []):
                raise DatasetError(f"{p}: column {col!r} missing")
        for row in reader:
            if row["split"] not in SPLITS:
                raise DatasetError(f"{p}: unknown split {row['split']!r}")
            lab = int(row["label"])
            if not 0 <= lab < objects:
                raise DatasetError(f"{p}: label {lab} out of range for the manifest's {objects} objects")
            out.append(Sample(row["split"], row["object"], lab, int(row["index"])))
    return out


def load_image(path, size: int) -> np.ndarray:
    """RGB uint8 [size, size, 3], PIL bilinear resize of the whole image."""
    with Image.open(path) as im:
        im = im.convert("RGB")
        if im.size != (size, size):
            im = im.resize((size, size), Image.BILINEAR)
        return np.asarray(im, dtype=np.uint8)


def read_wav(path):
    """Mono float32 in [-1, 1] (S16 / 32768) and the file's sample rate."""
    with wave.open(str(path), "rb") as w:
        if w.getsampwidth() != 2:
            raise DatasetError(f"{path}: expected 16-bit PCM")
        ch = w.getnchannels()
        sr = w.getframerate()
        raw = w.readframes(w.getnframes())
    x = np.frombuffer(raw, dtype="<i2").astype(np.float32) / 32768.0
    if ch > 1:
        x = x.reshape(-1, ch).mean(axis=1)
    return x, sr


def prepare_audio(x: np.ndarray, sr: int, target_sr: int, window: int) -> np.ndarray:
    """Resample to target_sr, take the first `window` samples, zero-pad."""
    if sr != target_sr:
        from scipy.signal import resample_poly
        g = gcd(sr, target_sr)
        x = resample_poly(x, target_sr // g, sr // g).astype(np.float32)
    out = np.zeros(window, dtype=np.float32)
    n = min(window, len(x))
    out[:n] = x[:n]
    return out


def sample_paths(data_dir, s: Sample):
    d = Path(data_dir)
    return {
        "vision": d / "vision" / s.split / s.obj / f"{s.index}.png",
        "touch": d / "touch" / s.split / s.obj / f"{s.index}.png",
        "audio": d / "audio" / s.split / s.obj / f"{s.index}.wav",
    }
