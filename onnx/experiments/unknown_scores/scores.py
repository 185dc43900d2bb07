"""Unknown-object scores for the shipped method (InfoNCE), validation objects only.

The node rejects a query as an unknown object when its nearest gallery
distance is above a calibrated threshold; on the test objects that score's
mean AUROC was 0.669 for the shipped models (target 0.9). This asks, on the
validation objects (never the test objects), whether another score the node
could compute from its gallery alone separates unknown objects better:

  nearest   minus the nearest entry's distance (the shipped rule)
  margin    the second object's nearest distance minus the first's
  centroid  minus the distance to the nearest object centroid (mean of its K entries, normalised)
  knn5      minus the mean distance to the 5 nearest entries
  csls      the best CSLS score, 2 cos(q, g) - r(q) - r(g), with r the mean cosine to the
            10 nearest gallery entries (of other objects, for a gallery entry): a hubness correction
  background  the nearest distance to a background of training-object entries (K = 5 new
            samples of each of the 150 training objects, which a bundle could carry) minus the
            nearest gallery distance: an unknown object should sit nearer the background

Same enrolment as the protocol: 40 validation objects enrolled with K = 5, the
last 10 by id unknown, every test-split query. Seeds 0-2 of the InfoNCE run (or
of another joint-space method of ow_bench.JOINT_SPACE, named second).

    cd onnx && PYTHONPATH=. VAT_CMR_OW_TAG=gc150 python experiments/unknown_scores/scores.py [OUT.json [METHOD]]
"""
import json
import sys

import numpy as np

from vatcmr.constants import CONFIGURATIONS, parse_config
from vatcmr.metrics import auroc
from vatcmr_train import config, ow_bench
from vatcmr_train.infonce import JointSpace
from vatcmr_train.open_world import NovelView, ReferenceView

R = 10   # neighbourhood of the CSLS correction


def scores(q, g, g_labels, background):
    cos = q @ g.T
    d = np.sqrt(np.maximum(2 - 2 * cos, 0))
    objs = np.unique(g_labels)
    per_obj = np.stack([d[:, g_labels == o].min(1) for o in objs], 1)
    two = np.sort(per_obj, 1)[:, :2]
    cent = np.stack([g[g_labels == o].mean(0) for o in objs])
    cent /= np.linalg.norm(cent, axis=1, keepdims=True)
    dc = np.sqrt(np.maximum(2 - 2 * q @ cent.T, 0))
    r_q = np.sort(cos, 1)[:, -R:].mean(1)
    gg = g @ g.T
    gg[g_labels[:, None] == g_labels[None, :]] = -np.inf     # other objects only
    r_g = np.sort(gg, 1)[:, -R:].mean(1)
    csls = 2 * cos - r_q[:, None] - r_g[None, :]
    d_bg = np.sqrt(np.maximum(2 - 2 * q @ background.T, 0)).min(1)
    return {"background": d_bg - two[:, 0], "nearest": -two[:, 0], "margin": two[:, 1] - two[:, 0], "centroid": -dc.min(1),
            "knn5": -np.sort(d, 1)[:, :5].mean(1), "csls": csls.max(1)}


def main():
    config.load()
    name = sys.argv[2] if len(sys.argv) > 2 else "infonce"
    fe = ow_bench.Features()
    view = NovelView(fe.tensors("val"), 5)
    ref = ReferenceView(fe.tensors("train"), 5)   # the background: K = 5 new samples of each training object
    out = {}
    for seed in ow_bench.SEEDS:
        f = {s: fe.infonce(seed, "val", s, name) for s in ("train", "test")}
        bg = fe.infonce(seed, "train", "test", name)
        per = {}
        for c in CONFIGURATIONS:
            qs, rs = parse_config(c)
            q = JointSpace.embed({m: f["test"][m][view.query_rows] for m in qs}, qs)
            g = JointSpace.embed({m: f["train"][m][view.gallery_rows] for m in rs}, rs)
            b = JointSpace.embed({m: bg[m][ref.gallery_rows] for m in rs}, rs)
            sc = scores(q, g, view.gallery_labels, b)
            per[c] = {n: auroc(s[~view.unknown], s[view.unknown]) for n, s in sc.items()}
        out[seed] = {n: float(np.mean([per[c][n] for c in CONFIGURATIONS])) for n in per[CONFIGURATIONS[0]]}
        out[seed]["per_config"] = per
        print(f"seed {seed}: " + ", ".join(f"{n} {v:.3f}" for n, v in out[seed].items() if n != "per_config"), flush=True)
    json.dump(out, sys.stdout if len(sys.argv) < 2 else open(sys.argv[1], "w"), indent=1, sort_keys=True)


if __name__ == "__main__":
    main()
