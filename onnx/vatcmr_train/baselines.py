"""Baselines on the same data and protocol (test queries vs train gallery, Euclidean).

CCA (closed-form Hotelling CCA, 20 components, checked against scikit-learn's
`CCA` in tests; Rasiwasia et al.): inputs are
  - vision: the preset-resized RGB image (the robot preset's 64x64 cache)
    average-pooled 4x4 to 16x16x3 = 768 values, pixel/255;
  - touch: the log-magnitude 2-D spectrum of each colour channel of the 64x64
    tactile image (mean removed), lowest 16x16 frequencies, 768 values: the
    contact lands anywhere on the pad, so a translation-invariant texture
    descriptor is the fair linear input (as the audio spectrum is for sound);
    the three channels are the three lights of the photometric-stereo sensor.
    Pooled pixels, as for vision, put CCA at MAP@5 0.10-0.12 on every touch
    configuration, far below the paper's 0.33-0.51;
  - audio: the log-magnitude spectrum of the 1 s clip (|rfft| averaged in 256
    equal-width bands 0-22.05 kHz, log1p);
  each reduced by PCA (fit on train) to 64 dims and standardised. CCA is fit on
  the paired train samples of the query and retrieval sides; a fused side is the
  concatenation of its two modalities' PCA features (the paper reports no CCA
  numbers for fused sides; ours are given for completeness).
ObjectFolder-style (DSCMR, the cross-sensory retrieval model of ObjectFolder,
  extended to multi-modal retrieval): on the same frozen encoder features as
  VAT-CMR, one 2-layer MLP per modality into a 200-d common space, a shared
  linear label classifier (label-space loss) plus the common-space invariance
  loss between the paired samples' representations; a fused side is the mean
  of its two modalities' common representations (late fusion). Adam 1e-3,
  batch 256, 30 epochs.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from vatcmr.constants import CONFIGURATIONS, MODALITIES, PRESETS, parse_config
from .tensors import load_tensors
from vatcmr.metrics import per_query_ap, retrieval_map

from .common import Logger, load_features, run_dir, set_threads, sha256_file, write_json


def raw_features(tensors, split):
    st = tensors[split]
    out = {}
    feats = []
    for s in range(0, st.n, 2048):
        x = st.touch[s:s + 2048].astype(np.float32) / 255.0
        x = x - x.mean(axis=(1, 2), keepdims=True)
        spec = np.abs(np.fft.fft2(x, axes=(1, 2)))[:, :16, :16, :]
        spec[:, 0, 0, :] = 0.0  # the mean, removed above (only rounding noise is left)
        feats.append(np.log1p(spec).reshape(len(x), -1))
    out["touch"] = np.concatenate(feats).astype(np.float32)
    for m in ("vision",):
        arr = getattr(st, m)
        n, h, w, c = arr.shape
        f = 4 if h % 4 == 0 else 1
        feats = []
        for s in range(0, n, 2048):
            x = arr[s:s + 2048].astype(np.float32) / 255.0
            x = x.reshape(len(x), h // f, f, w // f, f, c).mean(axis=(2, 4))
            feats.append(x.reshape(len(x), -1))
        out[m] = np.concatenate(feats)
    feats = []
    for s in range(0, st.n, 1024):
        X = np.abs(np.fft.rfft(st.audio[s:s + 1024], axis=1))
        nb = X.shape[1] // 256
        feats.append(np.log1p(X[:, :nb * 256].reshape(len(X), 256, nb).mean(axis=2) * 10))
    out["audio"] = np.concatenate(feats).astype(np.float32)
    return out


def fit_pca(train_raw, dims=64):
    """{modality: (PCA, mean, std)}: PCA fit on the training samples' raw features,
    and the mean and std of their projections (for standardising)."""
    from sklearn.decomposition import PCA
    fits = {}
    for m in MODALITIES:
        p = PCA(dims, random_state=0).fit(train_raw[m])
        tr = p.transform(train_raw[m])
        fits[m] = (p, tr.mean(0), tr.std(0) + 1e-6)
    return fits


def apply_pca(fits, raw_split):
    """One split's raw features through fit_pca's projections, standardised, float32."""
    return {m: ((p.transform(raw_split[m]) - mu) / sd).astype(np.float32) for m, (p, mu, sd) in fits.items()}


def pca_features(raw, dims=64):
    fits = fit_pca(raw["train"], dims)
    return {s: apply_pca(fits, raw[s]) for s in raw}


def map_at_k_hits(q, ql, g, gl, k=5):
    """Variant of AP@k normalised by the number of hits in the top k (not by min(k, R));
    reported beside MAP@5 for comparison with probes that use it."""
    import torch
    q, g = torch.as_tensor(np.asarray(q, np.float32)), torch.as_tensor(np.asarray(g, np.float32))
    ql, gl = np.asarray(ql), np.asarray(gl)
    out = []
    for s in range(0, len(q), 1024):
        d = torch.cdist(q[s:s + 1024], g)
        idx = torch.topk(d, k, largest=False).indices.numpy()
        rel = gl[idx] == ql[s:s + 1024, None]
        prec = np.cumsum(rel, 1) / np.arange(1, k + 1)
        out.append((prec * rel).sum(1) / np.maximum(rel.sum(1), 1))
    return float(np.concatenate(out).mean())


class ClosedFormCCA:
    """Textbook CCA (Hotelling): whiten each side, SVD of the whitened cross-covariance.

    Solves the same problem as sklearn's iterative NIPALS `CCA` (tests/test_baselines.py
    checks the canonical correlations against it); sklearn took 1,283 s for one fit on the
    25,500 x 64 train features on this shared machine, this takes well under a second.
    reg: ridge added to each covariance (relative to its mean eigenvalue)."""

    def __init__(self, n_components=20, reg=1e-4):
        self.n_components, self.reg = n_components, reg

    @staticmethod
    def _inv_sqrt(c, reg):
        w, v = np.linalg.eigh(c + reg * np.trace(c) / len(c) * np.eye(len(c)))
        return (v / np.sqrt(np.maximum(w, 1e-12))) @ v.T

    def fit(self, x, y):
        x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
        self.mx, self.my = x.mean(0), y.mean(0)
        xc, yc = x - self.mx, y - self.my
        n = len(x)
        wx = self._inv_sqrt(xc.T @ xc / n, self.reg)
        wy = self._inv_sqrt(yc.T @ yc / n, self.reg)
        u, sv, vt = np.linalg.svd(wx @ (xc.T @ yc / n) @ wy)
        k = self.n_components
        self.a, self.b, self.corr = wx @ u[:, :k], wy @ vt.T[:, :k], sv[:k]
        return self

    def transform(self, x, y=None):
        xs = (np.asarray(x, np.float64) - self.mx) @ self.a
        if y is None:
            return xs
        return xs, (np.asarray(y, np.float64) - self.my) @ self.b


def run_cca(feats, labels, configs=CONFIGURATIONS, n_components=20, max_iter=500, log=print):
    res = {}
    fits = {}
    for c in configs:
        q, r = parse_config(c)
        key = tuple(sorted([q, r]))
        side = lambda sd, split: np.concatenate([feats[split][m] for m in sd], axis=1)
        if key not in fits:
            t0 = time.time()
            a, b = key
            cca = ClosedFormCCA(n_components=n_components)
            cca.fit(side(a, "train"), side(b, "train"))
            fits[key] = cca
            log(f"CCA fit {a}|{b}: {time.time() - t0:.0f}s")
        cca = fits[key]
        a, b = key

        def proj(sd, split):
            x = side(sd, split)
            return (x - cca.mx) @ cca.a if sd == a else (x - cca.my) @ cca.b
        qe, ge = proj(q, "test"), proj(r, "train")
        m5, mf = retrieval_map(qe, labels["test"], ge, labels["train"])
        m5h = map_at_k_hits(qe, labels["test"], ge, labels["train"])
        res[c] = {"map_at_5": m5, "map": mf, "map_at_5_hits_normalised": m5h}
        log(f"CCA {c}: MAP@5 {m5:.4f} mAP {mf:.4f} (AP@5 normalised by hits in top 5: {m5h:.4f})")
    return res


class DSCMR(nn.Module):
    def __init__(self, dim=200, common=200, classes=20):
        super().__init__()
        self.maps = nn.ModuleDict({m: nn.Sequential(nn.Linear(dim, 512), nn.ReLU(), nn.Linear(512, common))
                                   for m in MODALITIES})
        self.cls = nn.Linear(common, classes)

    def side(self, sd, f):
        return torch.stack([self.maps[m](f[m]) for m in sd]).mean(0)


def run_objectfolder(feats, labels, configs=CONFIGURATIONS, epochs=30, batch=256, lr=1e-3, lam=0.1, seed=0,
                     log=print, full=True, keep_ap=None):
    """keep_ap: a dict that receives {config: per-query AP@5} (what paired.py compares)."""
    torch.manual_seed(seed)
    y = torch.from_numpy(np.asarray(labels["train"]))
    net = DSCMR(classes=int(y.max()) + 1)   # the training objects (20 for the paper's catalogue)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    tr = {m: torch.from_numpy(feats["train"][m]) for m in MODALITIES}
    n = len(y)
    rng = np.random.default_rng(seed)
    for ep in range(epochs):
        tot = 0.0
        for s in range(0, n, batch):
            idx = torch.from_numpy(rng.integers(0, n, batch))
            u = {m: net.maps[m](tr[m][idx]) for m in MODALITIES}
            loss = sum(F.cross_entropy(net.cls(u[m]), y[idx]) for m in MODALITIES)
            for i, a in enumerate(MODALITIES):
                for b in MODALITIES[i + 1:]:
                    loss = loss + lam * (u[a] - u[b]).pow(2).sum(1).mean()
            opt.zero_grad(); loss.backward(); opt.step()
            tot += loss.item()
        if ep % 10 == 9:
            log(f"objectfolder epoch {ep}: loss {tot / (n // batch + 1):.4f}")
    net.eval()
    res = {}
    with torch.no_grad():
        emb = lambda sd, split: net.side(sd, {m: torch.from_numpy(feats[split][m]) for m in sd}).numpy()
        for c in configs:
            q, r = parse_config(c)
            ap5, apf = per_query_ap(emb(q, "test"), labels["test"], emb(r, "train"), labels["train"], full=full)
            m5, mf = float(ap5.mean()), (float(apf.mean()) if full else None)
            if keep_ap is not None:
                keep_ap[c] = ap5
            res[c] = {"map_at_5": m5, "map": mf}
            log(f"ObjectFolder {c}: MAP@5 {m5:.4f} mAP {mf}")
    return res


def objectfolder_ap_path(features_path):
    return Path(features_path).with_name("objectfolder_ap5.npz")


def save_objectfolder_ap(features_path, ap):
    """Per-query AP@5 of the baseline (default seed and schedule) beside the features it was
    trained on, keyed by their hash, so paired.py need not train it again."""
    np.savez(objectfolder_ap_path(features_path), features_sha256=sha256_file(features_path),
             **{c: v for c, v in ap.items()})


def load_objectfolder_ap(features_path):
    """{config: per-query AP@5} saved for exactly these features, or None."""
    p = objectfolder_ap_path(features_path)
    if not p.is_file():
        return None
    z = np.load(p)
    if str(z["features_sha256"]) != sha256_file(features_path):
        return None
    return {c: z[c] for c in z.files if c != "features_sha256"}


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train baselines", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True, help="JSON output path")
    p.add_argument("--which", default="cca,objectfolder")
    p.add_argument("--features-run", default=None, help="run whose features_shared.npz the ObjectFolder baseline uses")
    p.add_argument("--cca-components", type=int, default=20)
    p.add_argument("--pca-dims", type=int, default=64)
    p.add_argument("--no-full-map", action="store_true", help="MAP@5 only (skip the full-ranking mAP sort)")
    a = p.parse_args(argv)
    set_threads()
    log = Logger(Path(a.out).with_suffix(".log"))
    t0 = time.time()
    tensors = load_tensors(a.data, PRESETS["robot"], log=log)
    labels = {s: tensors[s].labels for s in ("train", "val", "test")}
    out = {}
    outp = Path(a.out)
    if outp.is_file():
        import json
        out = json.loads(outp.read_text())
    if "cca" in a.which:
        t1 = time.time()
        raw = {s: raw_features(tensors, s) for s in ("train", "test")}
        feats = pca_features(raw, a.pca_dims)
        out["cca"] = run_cca(feats, labels, n_components=a.cca_components, log=log)
        out["cca_seconds"] = time.time() - t1
        out["cca_setup"] = {"components": a.cca_components, "pca_dims": a.pca_dims,
                            "vision": "16x16x3 average-pooled robot-preset image",
                            "touch": "log |2-D FFT| per colour channel, lowest 16x16 frequencies", "audio": "256-band log |rfft|"}
        write_json(outp, out)
    if "objectfolder" in a.which:
        t1 = time.time()
        fpath = run_dir(a.features_run) / "features_shared.npz"
        ap = {}
        out["objectfolder"] = run_objectfolder(load_features(fpath), labels, log=log, full=not a.no_full_map, keep_ap=ap)
        out["objectfolder_seconds"] = time.time() - t1
        save_objectfolder_ap(fpath, ap)
        write_json(outp, out)
    log(f"baselines done in {time.time() - t0:.0f}s")
    return out
