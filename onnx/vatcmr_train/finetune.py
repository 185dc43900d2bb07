"""Fine-tune a bundle's query encoder through the triplet loss (beyond the paper).

The paper's triplet stage, like `train.py`'s, works on frozen cross-entropy
features. This stage starts from a finished run (its encoders and its trained
head) and trains the bundle's query-modality encoder together with the fusion
module and the projector, with the same triplet loss and negatives. It is
meant for the bundles whose query encoder bounds retrieval: when the retrieval
side is already clustered almost perfectly, a query whose CE feature falls in
another object's cluster is missed by any head on that feature
(results/experiments/finetune_query_encoder: what it buys, and why the shipped
models do not use it).

The new run holds every bundle of the source run: the fine-tuned ones with
their own encoder set (`encoders_ft_<bundle>.pt`, `features_ft_<bundle>.npz`),
the others linked unchanged, so `export.py` and `paired.py` read it as any run.

    python -m vatcmr_train finetune --data DIR --from robot_hard30 --run robot_ft \\
        --bundles ta --epochs 3
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import time

import torch

from vatcmr.constants import BUNDLE_PAIRS, PRESETS, bundle_configurations, third_modality
from vatcmr.data import manifest_sha256

from .tensors import load_tensors

from .common import (Logger, extract_features, load_encoders, load_features, run_dir, save_features, set_threads,
                     write_json)
from .stages import evaluate_head, train_triplet


def _link(src, dst):
    """Hard link (the feature files are large), copy across file systems."""
    if dst.exists():
        return
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def finetune_bundle(a, b, src, rd, result, tensors, preset, labels, log):
    binfo = result["bundles"][b]
    pair = tuple(binfo["pair"])
    q = third_modality(pair)
    set_name = f"ft_{b}"
    encoders = load_encoders(src, binfo["encoder_set"], preset)
    feats = load_features(src / f"features_{binfo['encoder_set']}.npz")
    init = torch.load(src / f"head_{b}.pt", weights_only=False)
    t0 = time.time()
    head, hist, best_epoch = train_triplet(
        feats, labels, pair, rd / f"finetune_{b}.pt", log, a.epochs, a.batch, a.lr, a.seed,
        result["args"]["fusion"], anchors_per_epoch=a.anchors or None, mining=a.mining,
        encoders={q: encoders[q]}, tensors=tensors, init_head=init, encoder_lr=a.encoder_lr)
    seconds = time.time() - t0
    torch.save({m: e.state_dict() for m, e in encoders.items()}, rd / f"encoders_{set_name}.pt")
    ft = {s: dict(v) for s, v in feats.items()}
    for s in ft:
        ft[s][q] = extract_features(encoders[q], tensors, tensors[s], q)
    save_features(rd / f"features_{set_name}.npz", ft)
    test = evaluate_head(head, ft, labels, bundle_configurations(pair))
    torch.save(head.state_dict(), rd / f"head_{b}.pt")
    info = {"pair": list(pair), "encoder_set": set_name, "finetuned": [q], "init_run": str(src),
            "init_test": binfo["test"], "best_epoch": best_epoch, "test": test,
            "val_history": binfo.get("val_history", []), "finetune_history": hist,
            "finetune_seconds": seconds, "triplet_seconds": binfo.get("triplet_seconds")}
    write_json(rd / f"bundle_{b}.json", info)
    log(f"bundle {b} fine-tuned ({q}): best epoch {best_epoch}, test "
        + json.dumps({k: [round(binfo['test'][k]['map_at_5'], 4), round(v['map_at_5'], 4)] for k, v in test.items()}))
    return seconds


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train finetune", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--from", dest="src", required=True, help="finished run: its encoders and heads")
    p.add_argument("--run", required=True, help="the new run")
    p.add_argument("--bundles", default="ta", help="bundles whose query encoder is fine-tuned")
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--anchors", type=int, default=0, help="anchors per epoch (0 = all train samples)")
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--lr", type=float, default=1e-4, help="head lr (the paper's triplet lr)")
    p.add_argument("--encoder-lr", type=float, default=None, help="encoder lr (default: --lr)")
    p.add_argument("--mining", default="batch-hard", choices=["random", "batch-hard"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=None)
    a = p.parse_args(argv)
    set_threads(a.threads)
    src, rd = run_dir(a.src), run_dir(a.run)
    if src.resolve() == rd.resolve():
        raise SystemExit("--run must differ from --from")
    log = Logger(rd / "train.log")
    log("finetune args", vars(a))
    result = json.loads((src / "result.json").read_text())
    chosen = [b for b in a.bundles.split(",") if b]
    for b in chosen:
        if b not in BUNDLE_PAIRS or b not in result["bundles"]:
            raise SystemExit(f"bundle {b!r} is not in {src / 'result.json'}")
    preset = PRESETS[result["preset"]["name"]]
    tensors = load_tensors(a.data, preset, log=log)
    if manifest_sha256(a.data) != result["manifest_sha256"]:
        raise SystemExit(f"{a.data} is not the dataset {src.name} was trained on (manifest hash differs)")
    labels = {s: tensors[s].labels for s in ("train", "val", "test")}
    timings = {}
    for b, binfo in result["bundles"].items():
        if b in chosen:
            if (rd / f"bundle_{b}.json").is_file() and (rd / f"head_{b}.pt").is_file():
                log(f"bundle {b}: already fine-tuned")
                continue
            timings[f"finetune_{b}"] = finetune_bundle(a, b, src, rd, result, tensors, preset, labels, log)
        else:  # unchanged: the source's files
            for f in (f"head_{b}.pt", f"bundle_{b}.json", f"encoders_{binfo['encoder_set']}.pt",
                      f"features_{binfo['encoder_set']}.npz"):
                _link(src / f, rd / f)
    out = dict(result)
    out["args"] = {**result["args"], "finetune": vars(a), "run": a.run}
    out["bundles"] = {p_.stem[len("bundle_"):]: json.loads(p_.read_text()) for p_ in sorted(rd.glob("bundle_*.json"))}
    prev = json.loads((rd / "result.json").read_text()) if (rd / "result.json").is_file() else {}
    out["timings_s"] = {**result.get("timings_s", {}), **timings, **prev.get("timings_s", {})}
    write_json(rd / "result.json", out)
    log("done")
    return out
