"""Evaluates exported bundles with onnxruntime, independently of the Rust core.

The paper's protocol: test-split queries against the train split as the
gallery, MAP@5 (both normalisers), Recall@1 and full-ranking mAP
(vatcmr.metrics), and with --unknown-objects the open set, for every configuration
the bundles serve, from the bundle files alone (bundle.json + ONNX) and the
dataset's PNG/WAV files, preprocessed as the bundle contract says
(vatcmr.data). The Rust `vat-cmr eval` must agree with it within 0.005.

    python -m vatcmr_train eval_bundles --data DIR --models onnx/models --out py.json
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from vatcmr.constants import MODALITIES, parse_side
from vatcmr.data import load_image, prepare_audio, read_samples, read_wav, sample_paths
from vatcmr.metrics import auroc, fpr_at_95_tpr, per_query_results


def side_mods(side: str):
    return parse_side(side)


class Bundle:
    def __init__(self, d: Path):
        import onnxruntime as ort
        self.manifest = json.loads((d / "bundle.json").read_text())
        so = ort.SessionOptions()
        so.intra_op_num_threads = 1
        sess = lambda f: ort.InferenceSession(str(d / f), so, providers=["CPUExecutionProvider"])
        self.encoders = {m: sess(e["file"]) for m, e in self.manifest["encoders"].items()}
        self.fusion = sess(self.manifest["fusion"]["file"])
        self.pair = tuple(self.manifest["fusion"]["pair"])
        self.projector = sess(self.manifest["projector"]["file"])

    def inputs(self, data_dir, s, m):
        e = self.manifest["encoders"][m]
        p = sample_paths(data_dir, s)[m]
        if m == "audio":
            x, sr = read_wav(p)
            n = e["input_shape"][2]
            return prepare_audio(x, sr, e["sample_rate_hz"], n).reshape(1, 1, n)
        size = e["input_shape"][2]
        img = load_image(p, size).astype(np.float32) / 255.0
        img = (img - np.asarray(e["mean"], np.float32)) / np.asarray(e["std"], np.float32)
        return img.transpose(2, 0, 1)[None].astype(np.float32)

    def run(self, sess, *xs):
        names = [i.name for i in sess.get_inputs()]
        return sess.run(None, dict(zip(names, xs)))[0]

    def features(self, data_dir, samples, mods):
        return {m: np.concatenate([self.run(self.encoders[m], self.inputs(data_dir, s, m)) for s in samples]) for m in mods}

    def embed(self, feats, side):
        mods = side_mods(side)
        if len(mods) == 1:
            f = feats[mods[0]]
        else:
            if tuple(mods) != self.pair:
                raise ValueError(f"bundle {self.manifest['name']} fuses {self.pair}, not {mods}")
            f = np.concatenate([self.run(self.fusion, a[None], b[None]) for a, b in zip(feats[mods[0]], feats[mods[1]])])
        return np.concatenate([self.run(self.projector, x[None]) for x in f])


def open_set(known, unknown):
    """AUROC and FPR at 95% TPR for both rejection scores (minus the nearest distance, the margin)."""
    out = {}
    for name, key, sign in (("nearest_distance", "nearest", -1.0), ("margin", "margin", 1.0)):
        ks, us = sign * known[key], sign * unknown[key]
        out[name] = {"auroc": auroc(ks, us), "fpr_at_95_tpr": fpr_at_95_tpr(ks, us)}
    return out


def evaluate(data_dir, models_dir, k=5, unknown_objects=0):
    """Per configuration: MAP@k (both normalisers), Recall@1, mAP; with
    `unknown_objects` U > 0 the last U objects by id are left out of the gallery,
    the scores are over the other objects' queries, and "open_set" holds AUROC
    and FPR at 95% TPR of telling their queries from the unknown objects'."""
    data_dir, models_dir = Path(data_dir), Path(models_dir)
    samples = read_samples(data_dir)
    held_out = set(sorted({s.obj for s in samples})[::-1][:unknown_objects]) if unknown_objects else set()
    train = [s for s in samples if s.split == "train" and s.obj not in held_out]
    test = [s for s in samples if s.split == "test"]
    unknown_mask = np.array([s.obj in held_out for s in test])
    dirs = [models_dir] if (models_dir / "bundle.json").is_file() else sorted(p for p in models_dir.iterdir() if (p / "bundle.json").is_file())
    out = {}
    for d in dirs:
        b = Bundle(d)
        configs = b.manifest["configurations"]
        mods = sorted({m for c in configs for side in c.split("->") for m in side_mods(side)}, key=MODALITIES.index)
        ft, fg = b.features(data_dir, test, mods), b.features(data_dir, train, mods)
        for c in configs:
            q, r = c.split("->")
            if c in out:
                continue  # served by an earlier bundle in name order, as in Rust
            qe, ge = b.embed(ft, q), b.embed(fg, r)
            ql, gl = np.array([s.label for s in test]), np.array([s.label for s in train])
            res = per_query_results(qe, ql, ge, gl, k=k)
            known = {n: v[~unknown_mask] for n, v in res.items()}
            out[c] = {f"map_at_{k}": float(known["ap_k"].mean()), f"map_at_{k}_ref": float(known["ap_k_ref"].mean()),
                      "recall_at_1": float(known["hit_1"].mean()), "map": float(known["ap"].mean())}
            if held_out:
                out[c]["open_set"] = open_set(known, {n: v[unknown_mask] for n, v in res.items()})
    return out


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train eval_bundles", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--models", required=True)
    p.add_argument("--k", type=int, default=5)
    p.add_argument("--unknown-objects", type=int, default=0)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    res = evaluate(a.data, a.models, a.k, a.unknown_objects)
    Path(a.out).write_text(json.dumps(res, indent=2, sort_keys=True))
    for c, v in sorted(res.items()):
        print(f"{c:<24} MAP@{a.k} {v[f'map_at_{a.k}']:.4f}  mAP {v['map']:.4f}")
