"""The training tensor cache: a dataset decoded once (per the preprocessing
contract of `vatcmr.data`) into .npy memmaps, so that epochs only read them,
and batches as normalised torch tensors.

Decoded arrays are cached under cache_root()/<hash>/ (hash of the manifest bytes,
the preset sizes and CACHE_VERSION): CACHE_ROOT when set (tests point it
elsewhere), else the configuration's, $VAT_CMR_TENSOR_CACHE or the `tensors`
directory of the project cache ($VAT_CMR_CACHE).
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import numpy as np

from vatcmr.constants import MODALITIES, SPLITS
from vatcmr.data import DatasetError, load_image, manifest_sha256, prepare_audio, read_samples, read_wav, sample_paths

from .config import current

CACHE_ROOT: Path | None = None   # None: the configuration's tensor cache (config.Config.tensor_cache)
CACHE_VERSION = 2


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


def cache_root() -> Path:
    return CACHE_ROOT if CACHE_ROOT is not None else current().tensor_cache


def build_cache(data_dir, image_size, sample_rate_hz, window_samples, workers=2, log=print) -> Path:
    """Decode the dataset once into memmaps; returns the cache directory."""
    data_dir = Path(data_dir)
    key = cache_key(data_dir, image_size, sample_rate_hz, window_samples)
    final = cache_root() / key
    if (final / "meta.json").is_file():
        return final
    samples = read_samples(data_dir)
    tmp = cache_root() / f"{key}.tmp{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    meta = {"data_dir": str(data_dir), "manifest_sha256": manifest_sha256(data_dir),
            "image_size": image_size, "sample_rate_hz": sample_rate_hz,
            "window_samples": window_samples, "splits": {}, "objects": {}}
    for split in SPLITS:
        ss = sorted([s for s in samples if s.split == split], key=lambda s: (s.label, s.obj, s.index))
        if not ss and split == "train":
            raise DatasetError(f"split {split} is empty")   # a novel catalogue may have no val split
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
