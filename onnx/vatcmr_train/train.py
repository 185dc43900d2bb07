"""Train VAT-CMR end to end (resumable): CE stage(s) -> features -> triplet stage -> test MAP.

Stages, each checkpointed in the run directory (rerun the same command to resume):
  pre_vision, pre_touch  image encoders trained with cross-entropy on their own
                         modality; this replaces the ImageNet initialisation of the
                         paper's ResNets, which is not available offline (the
                         reference implementation pretrains the tactile branch the
                         same way).
  ce_<dominant>          cross-entropy on the dominant modality only (paper eq. 3);
                         only that encoder changes. The audio encoder keeps its
                         random initialisation unless audio is dominant, as in the
                         reference implementation.
  joint_<query>          (dominant "joint") the conventional alternative: one CE
                         on the joint head over [query feature, fused feature],
                         all encoders and the fusion trained, one model per query.
  triplet_<bundle>       encoders frozen, fusion + projector trained with the
                         triplet loss (margin 0.5, Adam 1e-4), model selection
                         by validation MAP@5.
Outputs: encoders_<set>.pt, features_<set>.npz, triplet_<bundle>.pt, result.json.
"""
from __future__ import annotations

import argparse
import json
import os
import time
import zlib

import numpy as np
import torch
import torch.nn.functional as F

from vatcmr.constants import BUNDLE_PAIRS, MODALITIES, PRESETS, bundle_configurations, third_modality
from vatcmr.data import manifest_sha256, object_count
from vatcmr.model import Classifier, make_encoder, make_fusion

from .common import Logger, extract_features, load_features, run_dir, save_features, set_threads, write_json
from .stages import evaluate_head, train_ce, train_triplet
from .tensors import load_tensors


def seeded_encoder(m, preset, seed):
    torch.manual_seed(seed * 1000 + zlib.crc32(m.encode()) % 1000)
    return make_encoder(m, preset)


def stratified_subset(labels, n, seed):
    if n is None or n >= len(labels):
        return None
    rng = np.random.default_rng(seed)
    classes = np.unique(labels)
    per = max(1, n // len(classes))
    return np.sort(np.concatenate([rng.permutation(np.flatnonzero(labels == c))[:per] for c in classes]))


def make_val_fn(tensors, heads_for, mods, n=1000):
    va = tensors["val"]
    idx = np.linspace(0, va.n - 1, min(n, va.n)).astype(int)

    @torch.no_grad()
    def val_fn(modules):
        correct, tot = 0, 0
        for s in range(0, len(idx), 250):
            bi = idx[s:s + 250]
            logits = heads_for(modules, tensors.batch(va, bi, mods))
            correct += int((logits.argmax(1).numpy() == va.labels[bi]).sum()); tot += len(bi)
        return {"val_acc": correct / tot}
    return val_fn


def make_novel_val_fn(tensors, novel, mods, encoder_key=lambda m: "encoder"):
    """Epoch selection on validation objects (the open-world protocol): kNN MAP@5
    of each modality's encoder features (modules[encoder_key(m)]) on a novel
    catalogue, its test samples querying its train samples (K = 5 per object in
    the protocol), inputs normalised with the training data's statistics; the
    mean over `mods` (one modality for a single-modality stage, all three for a
    joint model, whose encoders change together)."""
    from vatcmr.metrics import per_query_ap

    @torch.no_grad()
    def feats(encoder, m, split):
        return np.concatenate([encoder(tensors.batch(split, np.arange(s, min(s + 250, split.n)), (m,))[m]).numpy()
                               for s in range(0, split.n, 250)])

    def val_fn(modules):
        scores = []
        for m in mods:
            enc = modules[encoder_key(m)]
            ap5, _ = per_query_ap(feats(enc, m, novel["test"]), novel["test"].labels, feats(enc, m, novel["train"]),
                                  novel["train"].labels, full=False)
            scores.append(float(ap5.mean()))
        return {"val_objects_map5": float(np.mean(scores))}
    return val_fn


def train_single(tensors, rd, tag, m, encoder, head, epochs, batch, lr, log, seed, train_idx, novel=None):
    mods = (m,)
    modules = {"encoder": encoder, "head": head}

    def loss_fn(mo, inp, y):
        return F.cross_entropy(mo["head"](mo["encoder"](inp[m])), y)

    closed = make_val_fn(tensors, lambda mo, inp: mo["head"](mo["encoder"](inp[m])), mods)
    if novel is None:
        val_fn, key = closed, "val_acc"
    else:
        val_fn, key = _with_novel(closed, make_novel_val_fn(tensors, novel, mods))
    return train_ce(tensors, rd / f"{tag}.pt", modules, mods, loss_fn, epochs, batch, lr, log, seed,
                    train_idx, val_fn, select_key=key)


def _with_novel(closed, novel_fn):
    """(val_fn, select_key): closed-set accuracy logged beside, the validation-object score selecting."""
    return (lambda mo: {**closed(mo), **novel_fn(mo)}), "val_objects_map5"


def train_joint(tensors, rd, q, encoders, fusion, joint, epochs, batch, lr, log, seed, train_idx, novel=None):
    x, y_ = [m for m in MODALITIES if m != q]
    modules = {**{f"enc_{m}": encoders[m] for m in MODALITIES}, "fusion": fusion, "joint": joint}

    def logits(mo, inp):
        f = {m: mo[f"enc_{m}"](inp[m]) for m in MODALITIES}
        return mo["joint"](torch.cat([f[q], mo["fusion"](f[x], f[y_])], dim=1))

    closed = make_val_fn(tensors, logits, MODALITIES)
    val_fn, key = (closed, "val_acc") if novel is None else \
        _with_novel(closed, make_novel_val_fn(tensors, novel, MODALITIES, lambda m: f"enc_{m}"))
    return train_ce(tensors, rd / f"joint_{q}.pt", modules, MODALITIES,
                    lambda mo, inp, y: F.cross_entropy(logits(mo, inp), y), epochs, batch, lr, log, seed,
                    train_idx, val_fn, select_key=key)


def _state_hash(module) -> str:
    import hashlib
    h = hashlib.sha256()
    for k, v in module.state_dict().items():
        h.update(k.encode()); h.update(v.detach().cpu().numpy().tobytes())
    return h.hexdigest()[:20]


def modality_features(tensors, encoder, m, cache_dir, log):
    """{split: [N, 200]} features of one encoder, cached by the hash of its weights
    (runs that share an encoder share its features)."""
    cache = cache_dir / "featcache" / tensors.dir.name
    cache.mkdir(parents=True, exist_ok=True)
    cp = cache / f"{m}_{_state_hash(encoder)}.npz"
    if cp.is_file():
        z = np.load(cp)
        return {s: z[s] for s in ("train", "val", "test")}
    t0 = time.time()
    out = {s: extract_features(encoder, tensors, tensors[s], m) for s in ("train", "val", "test")}
    tmp = cp.with_suffix(f".tmp{os.getpid()}.npz")
    np.savez(tmp, **out)
    os.replace(tmp, cp)
    log(f"features {m} ({cp.name}): {time.time() - t0:.0f}s")
    return out


def features_for(tensors, encoders, path, log):
    """Features of every split for every modality (per-encoder cache, see modality_features)."""
    if path.is_file():
        return load_features(path)
    out = {s: {} for s in ("train", "val", "test")}
    for m in MODALITIES:
        f = modality_features(tensors, encoders[m], m, path.parent.parent, log)
        for s in out:
            out[s][m] = f[s]
    save_features(path, out)
    return out


def parse_args(argv):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--run", required=True, help="run name (under the runs root) or path")
    p.add_argument("--preset", default="robot", choices=sorted(PRESETS))
    p.add_argument("--dominant", default="audio", choices=list(MODALITIES) + ["joint"])
    p.add_argument("--fusion", default="attention", choices=["attention", "concat"])
    p.add_argument("--pre-epochs", type=int, default=4)
    p.add_argument("--ce-epochs", type=int, default=6)
    p.add_argument("--triplet-epochs", type=int, default=20)
    p.add_argument("--batch", type=int, default=None, help="CE batch (default: the preset's)")
    p.add_argument("--triplet-batch", type=int, default=64)
    p.add_argument("--triplet-anchors", type=int, default=4096, help="anchors per triplet epoch (0 = all)")
    p.add_argument("--lr-ce", type=float, default=1e-3)
    p.add_argument("--lr-triplet", type=float, default=1e-4)
    p.add_argument("--triplet-mining", default="random", choices=["random", "batch-hard"],
                   help="negatives: random other-label samples (paper) or the batch's hardest")
    p.add_argument("--max-train", type=int, default=None, help="CE on a stratified subset of train")
    p.add_argument("--max-steps", type=int, default=None, help="stop each CE stage after this many steps (paper preset on CPU)")
    p.add_argument("--bundles", default="vt,va,ta")
    p.add_argument("--init-from", default=None, help="run whose pre_vision/pre_touch checkpoints to reuse")
    p.add_argument("--only", default=None, help="comma list of CE stages to run (pre_vision, pre_touch, ce_audio, ...) then exit; for running stages as parallel processes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--select-on", default=None,
                   help="a novel (validation-object) dataset: CE stages keep the epoch with the best kNN MAP@5 of "
                        "their features there (test queries, train gallery) instead of closed-set val accuracy")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--workers", type=int, default=2, help="decode processes for the tensor cache")
    return p.parse_args(argv)


def main(argv=None):
    a = parse_args(argv)
    set_threads(a.threads)
    preset = PRESETS[a.preset]
    batch = a.batch or preset.batch_size
    rd = run_dir(a.run)
    log = Logger(rd / "train.log")
    log("args", vars(a))
    write_json(rd / "args.json", vars(a))
    t_start = time.time()
    tensors = load_tensors(a.data, preset, a.workers, log)
    novel = load_tensors(a.select_on, preset, a.workers, log) if a.select_on else None
    log(f"tensors ready: {tensors.dir} ({time.time() - t_start:.0f}s)")
    n_classes = object_count(a.data)   # the training catalogue's objects (20 for the paper's)
    train_idx = stratified_subset(tensors["train"].labels, a.max_train, a.seed)
    if train_idx is not None and a.max_steps:
        train_idx = train_idx[:a.max_steps * batch]
    elif a.max_steps:
        train_idx = np.random.default_rng(a.seed).permutation(tensors["train"].n)[:a.max_steps * batch]
    timings = {}
    bundles = [b for b in a.bundles.split(",") if b]
    for b in bundles:
        if b not in BUNDLE_PAIRS:
            raise SystemExit(f"unknown bundle {b!r}")

    # ---- stage 0: image encoders pretrained on their own labels (ImageNet substitute)
    src = run_dir(a.init_from) if a.init_from else rd
    base = {}
    only = a.only.split(",") if a.only is not None else []
    for m in MODALITIES:
        enc = seeded_encoder(m, preset, a.seed)
        if m != "audio" and (a.only is None or a.only == "features" or f"pre_{m}" in only
                             or (f"ce_{m}" in only and a.dominant == m)
                             or ("joint" in only and a.dominant == "joint")):   # the joint models start from them
            head = Classifier(n_classes).heads[m]
            t0 = time.time()
            hist = train_single(tensors, src, f"pre_{m}", m, enc, head, a.pre_epochs, batch, a.lr_ce, log,
                                a.seed, train_idx, novel)
            timings[f"pre_{m}"] = sum(h["seconds"] for h in hist)
            if f"pre_{m}" in only and a.dominant != m:
                modality_features(tensors, enc, m, rd.parent, log)   # this process's encoder is final
        base[m] = enc

    # ---- stage 1: dominant-modality CE
    sets = {}
    if a.only is not None and f"ce_{a.dominant}" not in only and "joint" not in only and a.only != "features":
        log("--only: done"); return None
    if a.dominant != "joint":
        encs = dict(base)
        d = a.dominant
        if a.ce_epochs > 0:
            head = Classifier(n_classes).heads[d]
            if d != "audio":  # continue from the pretraining (encoder and head)
                st = torch.load(src / f"pre_{d}.pt", weights_only=False)["modules"]
                head.load_state_dict(st["head"])
            hist = train_single(tensors, rd, f"ce_{d}", d, encs[d], head, a.ce_epochs, batch, a.lr_ce, log,
                                a.seed, train_idx, novel)
            timings[f"ce_{d}"] = sum(h["seconds"] for h in hist)
            if a.only is not None:
                modality_features(tensors, encs[d], d, rd.parent, log)
        for b in bundles:
            sets[b] = ("shared", encs)
    else:
        for b in bundles:
            q = third_modality(BUNDLE_PAIRS[b])
            encs = {m: seeded_encoder(m, preset, a.seed) for m in MODALITIES}
            for m in ("vision", "touch"):
                encs[m].load_state_dict(base[m].state_dict())
            torch.manual_seed(a.seed)
            fusion, joint = make_fusion(a.fusion), Classifier(n_classes).joint
            hist = train_joint(tensors, rd, q, encs, fusion, joint, a.ce_epochs, batch, a.lr_ce, log, a.seed,
                               train_idx, novel)
            timings[f"joint_{q}"] = sum(h["seconds"] for h in hist)
            sets[b] = (f"joint_{q}", encs)
    if a.only is not None and a.only != "features":
        log("--only: done"); return None

    # ---- features + triplet stage per bundle
    labels = {s: tensors[s].labels for s in ("train", "val", "test")}
    result = {"args": vars(a), "preset": preset.to_json(), "tensor_cache": str(tensors.dir),
              "manifest_sha256": manifest_sha256(a.data), "mean": tensors.meta["mean"],
              "std": tensors.meta["std"], "bundles": {}}
    feat_cache = {}
    for b in bundles:
        set_name, encs = sets[b]
        if set_name not in feat_cache:
            torch.save({m: e.state_dict() for m, e in encs.items()}, rd / f"encoders_{set_name}.pt")
            t0 = time.time()
            feat_cache[set_name] = features_for(tensors, encs, rd / f"features_{set_name}.npz", log)
            timings[f"features_{set_name}"] = time.time() - t0
        feats = feat_cache[set_name]
        if a.only == "features":
            continue
        pair = BUNDLE_PAIRS[b]
        bj = rd / f"bundle_{b}.json"
        if bj.is_file() and (rd / f"head_{b}.pt").is_file() and \
                len(json.loads(bj.read_text())["val_history"]) >= a.triplet_epochs:
            log(f"bundle {b}: already trained and evaluated ({bj.name})")
            continue
        t0 = time.time()
        head, hist, best_epoch = train_triplet(feats, labels, pair, rd / f"triplet_{b}.pt", log,
                                               a.triplet_epochs, a.triplet_batch, a.lr_triplet, a.seed,
                                               a.fusion, anchors_per_epoch=a.triplet_anchors or None,
                                               mining=a.triplet_mining)
        timings[f"triplet_{b}"] = sum(h["seconds"] for h in hist)
        test = evaluate_head(head, feats, labels, bundle_configurations(pair))
        # the validation split's scores too: choices between runs (Table III's dominant modality) are made on them
        val = evaluate_head(head, feats, labels, bundle_configurations(pair), query_split="val")
        torch.save(head.state_dict(), rd / f"head_{b}.pt")
        binfo = {"pair": list(pair), "encoder_set": set_name, "best_epoch": best_epoch,
                 "test": test, "val": val, "val_history": hist, "triplet_seconds": timings[f"triplet_{b}"]}
        write_json(rd / f"bundle_{b}.json", binfo)
        log(f"bundle {b} test: " + json.dumps({k: round(v['map_at_5'], 4) for k, v in test.items()}))
    if a.only == "features":
        log("--only features: done"); return None
    # merge the bundles of every invocation (bundles may be trained by parallel processes)
    for p_ in sorted(rd.glob("bundle_*.json")):
        result["bundles"][p_.stem[len("bundle_"):]] = json.loads(p_.read_text())
    prev = json.loads((rd / "result.json").read_text()) if (rd / "result.json").is_file() else {}
    result["timings_s"] = {**timings, **prev.get("timings_s", {})}  # first measurement of a stage wins
    result["wall_s_this_invocation"] = time.time() - t_start
    write_json(rd / "result.json", result)
    log("done")
    return result
