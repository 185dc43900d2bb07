"""Do the senses rank the training objects alike for a new object? (validation objects only)

kNN on class posteriors retrieves across senses only where the query's
posterior over the training objects resembles the gallery's. For each
validation object and each sense, this takes the mean posterior of its query
samples (the `test` split) and reports:
- own consistency: the share of the object's samples whose top training object
  is the object's most frequent one in that sense;
- agreement between two senses: the share of objects whose most frequent top
  training object is the same in both, and the mean cosine between the two
  mean posteriors;
- the mean entropy of one sample's posterior (nats; log 150 = 5.0 is flat).

    python posterior_agreement.py TAG [TAG...]      # e.g. gc150 pD pH pI
Reads $VAT_CMR_RUNS/ow_TAG/feats/sep_s0/val_test.npz (written by ow_bench) and
the labels of $VAT_CMR_DATA/protocol/TAG_val_seed1 (tensor cache order: by label).
"""
import itertools
import json
import os
import sys
from pathlib import Path

import numpy as np

CACHE = Path(os.environ.get("VAT_CMR_CACHE", Path.home() / ".cache/vat-cmr"))
RUNS = Path(os.environ.get("VAT_CMR_RUNS", CACHE / "runs"))
SENSES = ("vision", "touch", "audio")


def report(tag):
    f = np.load(RUNS / f"ow_{tag}" / "feats" / "sep_s0" / "val_test.npz")
    n = len(f["vision:post"])
    per = n // 50                      # 45 query samples per object, in label order
    labels = np.repeat(np.arange(50), per)
    out = {"tag": tag, "own_consistency": {}, "entropy": {}, "top1_agreement": {}, "mean_cosine": {}}
    modal, centroid = {}, {}
    for s in SENSES:
        p = f[f"{s}:post"].astype(np.float64)
        top = p.argmax(1)
        modal[s] = np.array([np.bincount(top[labels == o], minlength=p.shape[1]).argmax() for o in range(50)])
        out["own_consistency"][s] = round(float(np.mean(top == modal[s][labels])), 3)
        out["entropy"][s] = round(float(np.mean(-(p * np.log(np.clip(p, 1e-12, 1))).sum(1))), 3)
        c = np.stack([p[labels == o].mean(0) for o in range(50)])
        centroid[s] = c / np.linalg.norm(c, axis=1, keepdims=True)
    for a, b in itertools.combinations(SENSES, 2):
        out["top1_agreement"][f"{a}-{b}"] = round(float(np.mean(modal[a] == modal[b])), 3)
        out["mean_cosine"][f"{a}-{b}"] = round(float(np.mean((centroid[a] * centroid[b]).sum(1))), 3)
    return out


if __name__ == "__main__":
    for tag in sys.argv[1:]:
        print(json.dumps(report(tag)))
