"""Paired comparison of VAT-CMR and the ObjectFolder-style baseline, query by query.

Both see the same test queries, so for every one there is one AP@5 of each
(VAT-CMR on each bundle's own encoder features, the baseline on the frozen CE
features of --features-run, or on --of-features as a control); the difference
of the two MAP@5 values is the mean of the per-query differences. A paired bootstrap over the queries (resampling whole
queries) gives its 95% interval: an interval that excludes 0 is a win or a loss,
one that contains it is a tie at this test-set size. The baseline's per-query
AP@5 comes from baselines.py's run on the same features (objectfolder_ap5.npz
beside them, matched by hash); without it the baseline is retrained the same way.

    python -m vatcmr_train paired --head robot_hard30 --features-run robot_default \
        --data DATA --out results/paired.json
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from vatcmr.constants import BUNDLE_PAIRS, CONFIGURATIONS, PRESETS, bundle_configurations, parse_config
from .tensors import load_tensors
from vatcmr.metrics import ap_at_k

from .baselines import load_objectfolder_ap, objectfolder_ap_path, run_objectfolder
from .common import Logger, load_features, run_dir, set_threads, write_json
from .stages import BundleHead, embed_split


def paired_bootstrap(a, b, n_boot=10000, seed=0):
    """Mean of a - b and its 95% percentile interval over resampled queries."""
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    rng = np.random.default_rng(seed)
    means = np.empty(n_boot)
    for i in range(0, n_boot, 500):
        idx = rng.integers(0, len(d), size=(min(500, n_boot - i), len(d)))
        means[i:i + len(idx)] = d[idx].mean(1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(d.mean()), float(lo), float(hi)


def verdict(lo, hi):
    return "win" if lo > 0 else "loss" if hi < 0 else "tie"


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train paired", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--head", required=True, help="run with the VAT-CMR heads (head_<bundle>.pt)")
    p.add_argument("--features-run", required=True,
                   help="run whose features_shared.npz the baseline uses (VAT-CMR: each bundle's own encoder set)")
    p.add_argument("--of-features", default=None,
                   help="features .npz for the baseline instead (a control: the baseline on fine-tuned features)")
    p.add_argument("--out", required=True)
    p.add_argument("--boot", type=int, default=10000)
    p.add_argument("--bundles", default="vt,va,ta", help="the VAT-CMR bundles to compare (their configurations)")
    a = p.parse_args(argv)
    set_threads()
    log = Logger(Path(a.out).with_suffix(".log"))
    tensors = load_tensors(a.data, PRESETS["robot"], log=log)
    labels = {s: tensors[s].labels for s in ("train", "val", "test")}
    head_run = run_dir(a.head)
    result = json.loads((head_run / "result.json").read_text())
    ours, own = {}, {}
    for b in a.bundles.split(","):
        pair = BUNDLE_PAIRS[b]
        set_name = result["bundles"][b]["encoder_set"]
        if set_name not in own:
            own[set_name] = load_features(head_run / f"features_{set_name}.npz")
        head = BundleHead(pair, result["args"]["fusion"])
        head.load_state_dict(torch.load(head_run / f"head_{b}.pt", weights_only=False))
        head.eval()
        for c in bundle_configurations(pair):
            q, r = parse_config(c)
            f = own[set_name]
            ours[c] = ap_at_k(embed_split(head, f["test"], q), labels["test"],
                              embed_split(head, f["train"], r), labels["train"])
    # the baseline's per-query AP@5: saved by baselines.py for these very features, or
    # retrained exactly as baselines.py does (same seed and schedule)
    of_path = Path(a.of_features) if a.of_features else run_dir(a.features_run) / "features_shared.npz"
    of_ap = load_objectfolder_ap(of_path)
    if of_ap is None:
        of_ap = {}
        run_objectfolder(load_features(of_path), labels, log=log, full=False, keep_ap=of_ap)
    else:
        log(f"baseline per-query AP@5 from {objectfolder_ap_path(of_path)} (same features hash)")
    out = {"n_queries": int(len(labels["test"])), "bootstrap": a.boot, "configurations": {}}
    for c in [c for c in CONFIGURATIONS if c in ours]:
        of = of_ap[c]
        diff, lo, hi = paired_bootstrap(ours[c], of, a.boot)
        out["configurations"][c] = {
            "vatcmr_map_at_5": float(ours[c].mean()), "objectfolder_map_at_5": float(of.mean()),
            "difference": diff, "ci95": [lo, hi], "verdict": verdict(lo, hi),
            "queries_better": int((ours[c] > of).sum()), "queries_worse": int((ours[c] < of).sum())}
        log(f"{c}: VAT-CMR {ours[c].mean():.5f} OF {of.mean():.5f} diff {diff:+.5f} "
            f"[{lo:+.5f}, {hi:+.5f}] {verdict(lo, hi)}")
    write_json(Path(a.out), out)
    return out
