"""What a wrong cross-modal nearest object shares with the query (validation objects only).

Amendment 6's evidence (onnx/README.md): per modality, each validation object's
centroid of L2-normalised features; for each query object, its nearest other
object by cosine within one modality and, for InfoNCE's one space, its nearest
object across two. When that nearest object is wrong, how often does it share the
query's shape kind and material, and how far apart are their grades (the
within-material rank of the density, which the graded rules set with the grade)
and log radii, against random pairs?

    python grade_diagnostic.py TAG FEATURE_SET [FEATURE_SET...]
    python grade_diagnostic.py g100 infonce_s0 sep_s0

Reads $VAT_CMR_DATA/protocol/TAG_val_seed1 and $VAT_CMR_RUNS/ow_TAG/feats/SET/val_test.npz
(written by `ow_bench features`). Cross-modal lines are meaningful only for a
set with one space (InfoNCE); the `sep` encoders' spaces differ per modality.
"""
import csv
import json
import os
import sys
from pathlib import Path

import numpy as np

CACHE = Path(os.environ.get("VAT_CMR_CACHE", Path.home() / ".cache/vat-cmr"))
DATA = Path(os.environ.get("VAT_CMR_DATA", CACHE / "data")) / "protocol"
RUNS = Path(os.environ.get("VAT_CMR_RUNS", CACHE / "runs"))
PAIRS = [("vision", "vision"), ("touch", "touch"), ("audio", "audio"),
         ("vision", "touch"), ("vision", "audio"), ("touch", "audio")]


def main(tag, sets):
    d = DATA / f"{tag}_val_seed1"
    objs = json.loads((d / "manifest.json").read_text())["objects"]
    with open(d / "samples.csv", newline="") as f:
        lab = np.array([int(r["label"]) for r in csv.DictReader(f) if r["split"] == "test"])
    n = len(objs)
    kind = np.array([o["procedural"]["kind"] for o in objs])
    mat = np.array([o["procedural"]["material"] for o in objs])
    dens = np.array([o["physical"]["density_kg_m3"] for o in objs])
    grade = np.zeros(n)
    for m in set(mat):
        idx = np.flatnonzero(mat == m)
        grade[idx] = (np.argsort(np.argsort(dens[idx])) + 0.5) / len(idx)
    size = np.log([o["procedural"]["dimensions"]["radius_m"] for o in objs])
    off = ~np.eye(n, dtype=bool)
    rand = {"kind": (kind[:, None] == kind)[off].mean(), "mat": (mat[:, None] == mat)[off].mean(),
            "grade": np.abs(grade[:, None] - grade)[off].mean(), "size": np.abs(size[:, None] - size)[off].mean()}
    for fs in sets:
        z = np.load(RUNS / f"ow_{tag}" / "feats" / fs / "val_test.npz")
        cent = {}
        for m in ("vision", "touch", "audio"):
            x = z[m] / np.linalg.norm(z[m], axis=1, keepdims=True)
            c = np.stack([x[lab == i].mean(0) for i in range(n)])
            cent[m] = c / np.linalg.norm(c, axis=1, keepdims=True)
        for a, b in PAIRS:
            s = cent[a] @ cent[b].T
            if a == b:
                np.fill_diagonal(s, -np.inf)
            top = s.argmax(1)
            wrong = np.flatnonzero(top != np.arange(n))
            j = top[wrong]
            hit = "" if a == b else f"centroid top-1 {np.mean(top == np.arange(n)):.2f}; "
            print(f"{fs} {a}->{b}: {hit}wrong nearest: same kind {np.mean(kind[wrong] == kind[j]):.2f} "
                  f"(random {rand['kind']:.2f}), same material {np.mean(mat[wrong] == mat[j]):.2f} ({rand['mat']:.2f}), "
                  f"|grade difference| {np.abs(grade[wrong] - grade[j]).mean():.2f} ({rand['grade']:.2f}), "
                  f"|log radius difference| {np.abs(size[wrong] - size[j]).mean():.2f} ({rand['size']:.2f})")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2:])
