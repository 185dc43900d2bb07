"""Export a trained run to ONNX bundles (the contract in onnx/README.md) with parity checks.

For each bundle: vision.onnx, touch.onnx, audio.onnx (input -> [1,200]),
fusion.onnx (a, b -> [1,200]), projector.onnx ([1,200] -> L2-normalised [1,200]),
bundle.json. Opset 17, fixed shapes (batch 1), legacy TorchScript exporter
(dynamo=False). Parity: onnxruntime vs PyTorch on real dataset samples, max
abs difference <= 1e-4, else the export fails.
"""
from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np
import torch

from vatcmr.constants import (EMBEDDING_DIM, FEATURE_DIM, MODALITIES, PRESETS,
                              bundle_configurations, third_modality)
from .tensors import load_tensors

from .common import load_encoders, run_dir, sha256_file, write_json
from .stages import BundleHead

OPSET = 17
PARITY_TOL = 1e-4


class ParityError(Exception):
    pass


class _Fusion(torch.nn.Module):
    """Export wrapper. Attention fusion is rewritten with static shapes (batch 1, one
    token per side, 8 heads) from the nn.MultiheadAttention weights, so the graph has
    no Shape/Gather arithmetic; the parity check compares it with the original module."""

    def __init__(self, fusion):
        super().__init__()
        self.fusion = fusion
        self.mha = getattr(fusion, "attention", None)

    def _attend(self, q, kv):
        m = self.mha
        d, h = m.embed_dim, m.num_heads
        w, bias = m.in_proj_weight, m.in_proj_bias
        qp = torch.nn.functional.linear(q, w[:d], bias[:d]).reshape(1, h, 1, d // h)
        kp = torch.nn.functional.linear(kv, w[d:2 * d], bias[d:2 * d]).reshape(1, h, 1, d // h)
        vp = torch.nn.functional.linear(kv, w[2 * d:], bias[2 * d:]).reshape(1, h, 1, d // h)
        att = torch.softmax(qp @ kp.transpose(2, 3) / float(d // h) ** 0.5, dim=-1)
        o = (att @ vp).reshape(1, d)
        return m.out_proj(o)

    def forward(self, a, b):
        if self.mha is None:
            return self.fusion(a, b)
        return (self._attend(a, b) + self._attend(b, a)) / 2


def _export(module, args, path, in_names, out_names):
    module.eval()
    torch.onnx.export(module, args, str(path), opset_version=OPSET, dynamo=False,
                      input_names=in_names, output_names=out_names, do_constant_folding=True)


def _ort(path):
    import onnxruntime as ort
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


def _parity(sess, module, inputs: list, names):
    worst = 0.0
    with torch.no_grad():
        for inp in inputs:
            ref = module(*[torch.from_numpy(x) for x in inp]).numpy()
            got = sess.run(None, dict(zip(names, inp)))[0]
            if got.shape != ref.shape:
                raise ParityError(f"shape {got.shape} != {ref.shape}")
            worst = max(worst, float(np.abs(got - ref).max()))
    if not worst <= PARITY_TOL:
        raise ParityError(f"max abs diff {worst:.3g} > {PARITY_TOL}")
    return worst


def encoder_entries(preset, mean, std):
    """bundle.json's "encoders": files, input shapes and the image normalisation."""
    H, N = preset.image_size, preset.window_samples
    return {
        "vision": {"file": "vision.onnx", "input_shape": [1, 3, H, H], "mean": mean["vision"], "std": std["vision"]},
        "touch": {"file": "touch.onnx", "input_shape": [1, 3, H, H], "mean": mean["touch"], "std": std["touch"]},
        "audio": {"file": "audio.onnx", "input_shape": [1, 1, N], "sample_rate_hz": preset.sample_rate_hz,
                  "window_samples": N},
    }


def export_bundle(run, bundle, out_dir, data_dir, n_parity=8, log=print):
    rd = run_dir(run)
    result = json.loads((rd / "result.json").read_text())
    preset = PRESETS[result["preset"]["name"]]
    binfo = result["bundles"][bundle]
    pair = tuple(binfo["pair"])
    encoders = load_encoders(rd, binfo["encoder_set"], preset)
    head = BundleHead(pair, result["args"]["fusion"])
    head.load_state_dict(torch.load(rd / f"head_{bundle}.pt", weights_only=False))
    head.eval()

    tensors = load_tensors(data_dir, preset, log=log)
    te = tensors["test"]
    idx = np.linspace(0, te.n - 1, n_parity).astype(int)
    batch = tensors.batch(te, idx)

    out = Path(out_dir)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    H = preset.image_size
    N = preset.window_samples
    parity = {}
    feats = {m: [] for m in MODALITIES}
    for m in MODALITIES:
        shape = (1, 1, N) if m == "audio" else (1, 3, H, H)
        _export(encoders[m], (torch.zeros(shape),), out / f"{m}.onnx", ["input"], ["feature"])
        sess = _ort(out / f"{m}.onnx")
        samples = [[batch[m][i:i + 1].numpy()] for i in range(len(idx))]
        parity[m] = _parity(sess, encoders[m], samples, ["input"])
        with torch.no_grad():
            feats[m] = [encoders[m](torch.from_numpy(s[0])).numpy() for s in samples]
    fusion = _Fusion(head.fusion).eval()
    z = torch.zeros(1, FEATURE_DIM)
    _export(fusion, (z, z), out / "fusion.onnx", ["a", "b"], ["fused"])
    a_m, b_m = pair
    parity["fusion"] = _parity(_ort(out / "fusion.onnx"), head.fusion,
                               [[feats[a_m][i], feats[b_m][i]] for i in range(len(idx))], ["a", "b"])
    _export(head.projector, (z,), out / "projector.onnx", ["feature"], ["embedding"])
    proj_in = [[f] for m in MODALITIES for f in feats[m]]
    with torch.no_grad():
        proj_in += [[fusion(torch.from_numpy(feats[a_m][i]), torch.from_numpy(feats[b_m][i])).numpy()]
                    for i in range(len(idx))]
    parity["projector"] = _parity(_ort(out / "projector.onnx"), head.projector, proj_in, ["feature"])

    files = ["vision.onnx", "touch.onnx", "audio.onnx", "fusion.onnx", "projector.onnx"]
    mean, std = result["mean"], result["std"]
    configs = bundle_configurations(pair)
    dominant = result["args"]["dominant"]
    bj = {
        "format_version": 1,
        "name": out.name,
        "preset": preset.name,
        "feature_dim": FEATURE_DIM,
        "embedding_dim": EMBEDDING_DIM,
        "encoders": encoder_entries(preset, mean, std),
        "fusion": {"file": "fusion.onnx", "pair": list(pair)},
        "projector": {"file": "projector.onnx"},
        "dominant_modality": dominant,
        "query_modality": third_modality(pair),
        "configurations": configs,
        "dataset_manifest_sha256": result["manifest_sha256"],
        "map": {c: binfo["test"][c] for c in configs},
        "parity_max_abs": parity,
        "opset": OPSET,
        "files_sha256": {f: sha256_file(out / f) for f in files},
    }
    write_json(out / "bundle.json", bj)
    log(f"exported {out}: parity {parity}")
    return bj


class _JointEncoder(torch.nn.Module):
    """A joint-space (InfoNCE) modality: encoder, linear map, L2 normalisation."""

    def __init__(self, encoder, proj):
        super().__init__()
        self.encoder, self.proj = encoder, proj

    def forward(self, x):
        y = self.proj(self.encoder(x))
        return y / torch.sqrt(torch.clamp((y * y).sum(dim=1, keepdim=True), min=1e-24))


class _MeanFusion(torch.nn.Module):
    def forward(self, a, b):
        return (a + b) / 2


class _Normalise(torch.nn.Module):
    def forward(self, x):
        return x / torch.sqrt(torch.clamp((x * x).sum(dim=1, keepdim=True), min=1e-24))


def export_joint_space(run, out_root, data_dir, prefix="robot", n_parity=8, log=print):
    """The InfoNCE model (vatcmr_train.infonce) in the bundle contract: each
    modality's encoder outputs its normalised embedding, the fusion is the mean
    of the two and the projector the L2 normalisation, so the three bundles share
    one space (a fused side is the normalised mean, as evaluated)."""
    from vatcmr.constants import BUNDLE_PAIRS
    from vatcmr.data import manifest_sha256
    from .infonce import InfoNCEModel
    rd = run_dir(run)
    args = json.loads((rd / "args.json").read_text())
    preset = PRESETS[args["preset"]]
    st = torch.load(rd / "infonce.pt", map_location="cpu", weights_only=False)
    model = InfoNCEModel(preset, args["seed"])
    model.load_state_dict(st["modules"]["model"])
    model.eval()
    tensors = load_tensors(data_dir, preset, log=log)
    world = json.loads((Path(data_dir) / "manifest.json").read_text()).get("world")
    te = tensors["test"] if tensors["test"].n else tensors["train"]   # a catalogue of train samples only (amendment 5)
    idx = np.linspace(0, te.n - 1, n_parity).astype(int)
    batch = tensors.batch(te, idx)
    H, N = preset.image_size, preset.window_samples
    out = {}
    for b, pair in BUNDLE_PAIRS.items():
        d = Path(out_root) / f"{prefix}_{b}"
        if d.exists():
            shutil.rmtree(d)
        d.mkdir(parents=True)
        parity, feats = {}, {}
        for m in MODALITIES:
            enc = _JointEncoder(model.enc[m], model.proj[m]).eval()
            shape = (1, 1, N) if m == "audio" else (1, 3, H, H)
            _export(enc, (torch.zeros(shape),), d / f"{m}.onnx", ["input"], ["feature"])
            samples = [[batch[m][i:i + 1].numpy()] for i in range(len(idx))]
            parity[m] = _parity(_ort(d / f"{m}.onnx"), enc, samples, ["input"])
            with torch.no_grad():
                feats[m] = [enc(torch.from_numpy(x[0])).numpy() for x in samples]
        z = torch.zeros(1, FEATURE_DIM)
        _export(_MeanFusion(), (z, z), d / "fusion.onnx", ["a", "b"], ["fused"])
        a_m, b_m = pair
        parity["fusion"] = _parity(_ort(d / "fusion.onnx"), _MeanFusion(),
                                   [[feats[a_m][i], feats[b_m][i]] for i in range(len(idx))], ["a", "b"])
        _export(_Normalise(), (z,), d / "projector.onnx", ["feature"], ["embedding"])
        parity["projector"] = _parity(_ort(d / "projector.onnx"), _Normalise(),
                                      [[f] for m in MODALITIES for f in feats[m]], ["feature"])
        files = ["vision.onnx", "touch.onnx", "audio.onnx", "fusion.onnx", "projector.onnx"]
        mean, std = tensors.meta["mean"], tensors.meta["std"]
        configs = bundle_configurations(pair)
        bj = {
            "format_version": 1, "name": d.name, "preset": preset.name,
            **({"world": world} if world else {}),   # the named world it was trained in (vat-cmr eval warns on another)
            "feature_dim": FEATURE_DIM, "embedding_dim": EMBEDDING_DIM,
            "encoders": encoder_entries(preset, mean, std),
            "fusion": {"file": "fusion.onnx", "pair": list(pair)},
            "projector": {"file": "projector.onnx"},
            "method": "supcon" if args.get("supervised") else "infonce",   # the loss (amendment 15)
            "query_modality": third_modality(pair),
            "configurations": configs,
            "dataset_manifest_sha256": manifest_sha256(data_dir),
            "parity_max_abs": parity,
            "opset": OPSET,
            "files_sha256": {f: sha256_file(d / f) for f in files},
        }
        write_json(d / "bundle.json", bj)
        log(f"exported {d}: parity {parity}")
        out[b] = bj
    return out


def bench_bundle(bundle_dir, repeats=200, threads=1):
    """Median ms for one query set: three encoders + fusion + projector (x2), onnxruntime."""
    import onnxruntime as ort
    d = Path(bundle_dir)
    bj = json.loads((d / "bundle.json").read_text())
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    sess = {k: ort.InferenceSession(str(d / f"{k}.onnx"), so, providers=["CPUExecutionProvider"])
            for k in ("vision", "touch", "audio", "fusion", "projector")}
    xs = {m: np.random.default_rng(0).standard_normal(bj["encoders"][m]["input_shape"]).astype(np.float32)
          for m in MODALITIES}
    a_m, b_m = bj["fusion"]["pair"]
    times = []
    for r in range(repeats + 10):
        t0 = time.perf_counter()
        f = {m: sess[m].run(None, {"input": xs[m]})[0] for m in MODALITIES}
        fused = sess["fusion"].run(None, {"a": f[a_m], "b": f[b_m]})[0]
        q = third_modality((a_m, b_m))
        sess["projector"].run(None, {"feature": f[q]})
        sess["projector"].run(None, {"feature": fused})
        if r >= 10:
            times.append((time.perf_counter() - t0) * 1000)
    return float(np.median(times)), float(np.percentile(times, 95))


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train export", description=__doc__)
    p.add_argument("--run", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "models"))
    p.add_argument("--prefix", default=None, help="bundle name prefix (default: the preset name)")
    p.add_argument("--bundles", default=None)
    p.add_argument("--bench", action="store_true")
    p.add_argument("--joint-space", action="store_true",
                   help="the run is an InfoNCE run (vatcmr_train.infonce): export its one space as the three bundles")
    a = p.parse_args(argv)
    if a.joint_space:
        out = export_joint_space(a.run, a.out, a.data, a.prefix or "robot")
        if a.bench:
            for b in out:
                med, p95 = bench_bundle(Path(a.out) / f"{a.prefix or 'robot'}_{b}")
                print(f"{a.prefix or 'robot'}_{b}: onnxruntime 1 thread, query set median {med:.2f} ms, p95 {p95:.2f} ms")
        return out
    rd = run_dir(a.run)
    result = json.loads((rd / "result.json").read_text())
    prefix = a.prefix or result["preset"]["name"]
    bundles = a.bundles.split(",") if a.bundles else list(result["bundles"])
    out = {}
    for b in bundles:
        bj = export_bundle(a.run, b, Path(a.out) / f"{prefix}_{b}", a.data)
        out[b] = bj
        if a.bench:
            med, p95 = bench_bundle(Path(a.out) / f"{prefix}_{b}")
            print(f"{prefix}_{b}: onnxruntime 1 thread, query set median {med:.2f} ms, p95 {p95:.2f} ms")
    return out
