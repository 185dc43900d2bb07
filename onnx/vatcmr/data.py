"""Dataset loading: samples.csv + PNG/WAV -> cached .npy memmaps -> normalised tensors.

Layout (docs/dataset.md): DIR/{vision,touch}/{split}/{object}/{index}.png,
DIR/audio/{split}/{object}/{index}.wav, DIR/samples.csv, DIR/manifest.json.

Preprocessing is the bundle contract's: images decoded to RGB, resized with PIL
bilinear (whole image, no crop) to the preset size, x = pixel/255, then
(x - mean) / std per channel; audio mono S16 / 32768, resampled to the preset
rate (scipy resample_poly) when the file rate differs, the first N samples,
zero-padded.

Decoded arrays are cached under CACHE_ROOT/<hash>/ (hash of the manifest bytes,
the preset sizes and CACHE_VERSION) so that epochs only read memmaps.
"""
from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import wave
from dataclasses import dataclass
from math import gcd
from pathlib import Path

import numpy as np
from PIL import Image

from .constants import MODALITIES, SPLITS

CACHE_ROOT = Path(os.environ.get("VATCMR_TENSOR_CACHE", "/root/.cache/vat-cmr/tensors"))
CACHE_VERSION = 2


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


def read_samples(data_dir) -> list:
    p = Path(data_dir) / "samples.csv"
    if not p.is_file():
        raise DatasetError(f"{p} not found")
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
            if not 0 <= lab < 20:
                raise DatasetError(f"{p}: label {lab} out of range")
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


def _decode_one(args):
    data_dir, s, size, sr, window = args
    p = sample_paths(data_dir, s)
    v = load_image(p["vision"], size)
    t = load_image(p["touch"], size)
    a, fsr = read_wav(p["audio"])
    a = prepare_audio(a, fsr, sr, window)
    return v, t, a


class SplitTensors:
    """Decoded arrays of one split: vision/touch uint8 NHWC, audio float32 [N, window]."""

    def __init__(self, d: Path, split: str):
        self.vision = np.load(d / f"{split}_vision.npy", mmap_mode="r")
        self.touch = np.load(d / f"{split}_touch.npy", mmap_mode="r")
        self.audio = np.load(d / f"{split}_audio.npy", mmap_mode="r")
        self.labels = np.load(d / f"{split}_labels.npy")
        self.n = len(self.labels)

    def subset(self, idx):
        s = object.__new__(SplitTensors)
        idx = np.asarray(idx)
        s.vision, s.touch, s.audio = self.vision[idx], self.touch[idx], self.audio[idx]
        s.labels = self.labels[idx]
        s.n = len(idx)
        return s


class Tensors:
    """All splits of a dataset for one preset, plus normalisation statistics."""

    def __init__(self, cache_dir: Path):
        self.dir = cache_dir
        meta = json.loads((cache_dir / "meta.json").read_text())
        self.meta = meta
        self.mean = {m: np.array(meta["mean"][m], np.float32) for m in ("vision", "touch")}
        self.std = {m: np.array(meta["std"][m], np.float32) for m in ("vision", "touch")}
        self.splits = {s: SplitTensors(cache_dir, s) for s in SPLITS}

    def __getitem__(self, split) -> SplitTensors:
        return self.splits[split]

    def batch(self, split_t: SplitTensors, idx, mods=MODALITIES):
        """Torch tensors (preprocessed per the contract) for the rows idx."""
        import torch
        idx = np.asarray(idx)
        out = {}
        for m in mods:
            if m == "audio":
                out[m] = torch.from_numpy(np.ascontiguousarray(split_t.audio[idx], np.float32)).unsqueeze(1)
            else:
                arr = getattr(split_t, m)[idx]
                x = arr.astype(np.float32) / 255.0
                x = (x - self.mean[m]) / self.std[m]
                out[m] = torch.from_numpy(np.ascontiguousarray(x.transpose(0, 3, 1, 2)))
        return out


def cache_key(data_dir, image_size, sample_rate_hz, window_samples) -> str:
    h = hashlib.sha256()
    h.update(manifest_sha256(data_dir).encode())
    h.update(f"{image_size}/{sample_rate_hz}/{window_samples}/v{CACHE_VERSION}".encode())
    return h.hexdigest()[:16]


def build_cache(data_dir, image_size, sample_rate_hz, window_samples, workers=2, log=print) -> Path:
    """Decode the dataset once into memmaps; returns the cache directory."""
    data_dir = Path(data_dir)
    key = cache_key(data_dir, image_size, sample_rate_hz, window_samples)
    final = CACHE_ROOT / key
    if (final / "meta.json").is_file():
        return final
    samples = read_samples(data_dir)
    tmp = CACHE_ROOT / f"{key}.tmp{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    meta = {"data_dir": str(data_dir), "manifest_sha256": manifest_sha256(data_dir),
            "image_size": image_size, "sample_rate_hz": sample_rate_hz,
            "window_samples": window_samples, "splits": {}, "objects": {}}
    for split in SPLITS:
        ss = sorted([s for s in samples if s.split == split], key=lambda s: (s.label, s.obj, s.index))
        if not ss:
            raise DatasetError(f"split {split} is empty")
        n = len(ss)
        V = np.lib.format.open_memmap(tmp / f"{split}_vision.npy", "w+", np.uint8, (n, image_size, image_size, 3))
        T = np.lib.format.open_memmap(tmp / f"{split}_touch.npy", "w+", np.uint8, (n, image_size, image_size, 3))
        A = np.lib.format.open_memmap(tmp / f"{split}_audio.npy", "w+", np.float32, (n, window_samples))
        args = [(str(data_dir), s, image_size, sample_rate_hz, window_samples) for s in ss]
        if workers > 1:
            import multiprocessing as mp
            with mp.get_context("fork").Pool(workers) as pool:
                it = pool.imap(_decode_one, args, chunksize=32)
                for i, (v, t, a) in enumerate(it):
                    V[i], T[i], A[i] = v, t, a
        else:
            for i, a_ in enumerate(args):
                V[i], T[i], A[i] = _decode_one(a_)
        V.flush(); T.flush(); A.flush()
        np.save(tmp / f"{split}_labels.npy", np.array([s.label for s in ss], np.int64))
        meta["splits"][split] = n
        for s in ss:
            meta["objects"][s.obj] = s.label
        if split == "train":
            meta["mean"], meta["std"] = {}, {}
            for m, arr in (("vision", V), ("touch", T)):
                step = max(1, n // 2000)
                sub = arr[::step].astype(np.float64) / 255.0
                meta["mean"][m] = sub.mean(axis=(0, 1, 2)).tolist()
                meta["std"][m] = np.maximum(sub.std(axis=(0, 1, 2)), 1e-3).tolist()
        log(f"cached {split}: {n} samples")
        del V, T, A
    (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
    try:
        tmp.rename(final)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)  # another process won the race
    return final


def load_tensors(data_dir, preset, workers=2, log=print) -> Tensors:
    d = build_cache(data_dir, preset.image_size, preset.sample_rate_hz, preset.window_samples, workers, log)
    return Tensors(d)
