"""The open-world benchmark's views and scoring (onnx/README.md, "The open-world
protocol" and its amendments): which rows of a catalogue's tensor cache enrol
and which query, for novel objects (validation or test catalogue), the mixed
gallery and new samples of the training objects, and the per-query results of
any method that embeds the sides of a configuration.

A method is anything with `embed(feats, side, config) -> [N, D]`, where
`feats` is the method's own per-row inputs for one split of one catalogue (a
dict of arrays indexed by row), `side` a tuple of modalities and `config` the
configuration being scored (a method may embed a side differently per
configuration, as VAT-CMR's per-bundle heads do); `ow_bench` holds them.

Rows of a tensor cache are sorted by (label, object, index), so a sample's
index within its object is its rank within its label (`rank_in_label`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from vatcmr.constants import CONFIGURATIONS, parse_config
from vatcmr.metrics import per_query_ap, per_query_results

UNKNOWN_OBJECTS = 10
KS = (1, 3, 5)
MIXED_OFFSET = 100_000   # labels of the mixed gallery's distractors (training objects), kept apart from novel labels


def rank_in_label(labels) -> np.ndarray:
    """Position of each row among the rows of its label (rows sorted by label, then index)."""
    labels = np.asarray(labels)
    if np.any(np.diff(labels) < 0):
        raise ValueError("rows are not sorted by label")
    first = np.searchsorted(labels, labels, side="left")
    return np.arange(len(labels)) - first


def held_out_labels(meta_objects: dict, count: int = UNKNOWN_OBJECTS) -> set:
    """Labels of the last `count` object ids, sorted as `vat-cmr eval --unknown-objects` sorts them."""
    ids = sorted(meta_objects)
    if count >= len(ids):
        raise ValueError(f"holding out {count} of {len(ids)} objects leaves no gallery")
    return {int(meta_objects[o]) for o in ids[len(ids) - count:]} if count else set()


class NovelView:
    """Enrolment on a novel catalogue: gallery = `train` rows with rank < k of the
    objects not held out; queries = every `test` row, `unknown` marking the held-out ones."""

    def __init__(self, tensors, k: int, unknown_objects: int = UNKNOWN_OBJECTS):
        tr, te = tensors["train"], tensors["test"]
        self.held_out = held_out_labels(tensors.meta["objects"], unknown_objects)
        rank = rank_in_label(tr.labels)
        keep = (rank < k) & ~np.isin(tr.labels, list(self.held_out))
        enrolled = set(np.unique(tr.labels)) - self.held_out
        counts = np.bincount(tr.labels[keep], minlength=int(tr.labels.max()) + 1)
        short = sorted(int(o) for o in enrolled if counts[o] < k)
        if short:
            raise ValueError(f"objects (labels) with fewer than {k} train samples: {short[:5]}")
        self.k = k
        self.gallery_rows = np.flatnonzero(keep)
        self.gallery_labels = tr.labels[self.gallery_rows]
        self.query_rows = np.arange(te.n)
        self.query_labels = te.labels
        self.unknown = np.isin(te.labels, list(self.held_out))


class ReferenceView:
    """New samples of the training objects: gallery = their `test` rows with rank < k,
    queries = their `test` rows with rank >= k (amendment 1: samples k..29)."""

    def __init__(self, tensors, k: int):
        te = tensors["test"]
        rank = rank_in_label(te.labels)
        self.k = k
        self.gallery_rows = np.flatnonzero(rank < k)
        self.gallery_labels = te.labels[self.gallery_rows]
        self.query_rows = np.flatnonzero(rank >= k)
        self.query_labels = te.labels[self.query_rows]


def _take(feats, rows):
    return {n: v[rows] for n, v in feats.items()}


def config_results(method, q_feats, q_labels, g_feats, g_labels, configs=CONFIGURATIONS, k: int = 5):
    """{config: per_query_results} (AP@k both normalisers, hit@1, AP, nearest, margin)."""
    out = {}
    for c in configs:
        qs, rs = parse_config(c)
        out[c] = per_query_results(method.embed(q_feats, qs, c), q_labels, method.embed(g_feats, rs, c), g_labels, k=k)
    return out


def novel_results(method, feats, view: NovelView, configs=CONFIGURATIONS, k: int = 5, distractors=None):
    """Per-query results on a novel catalogue (feats: {"train": ..., "test": ...} of that catalogue).
    distractors: (feats of the training objects' test split, ReferenceView) to add their
    gallery rows (the mixed gallery)."""
    g_feats = _take(feats["train"], view.gallery_rows)
    g_labels = view.gallery_labels
    if distractors is not None:
        dfeats, dview = distractors
        g_feats = {n: np.concatenate([g_feats[n], dfeats[n][dview.gallery_rows]]) for n in g_feats}
        g_labels = np.concatenate([g_labels, dview.gallery_labels + MIXED_OFFSET])
    return config_results(method, _take(feats["test"], view.query_rows), view.query_labels, g_feats, g_labels,
                          configs, k)


def reference_results(method, test_feats, view: ReferenceView, configs=CONFIGURATIONS, k: int = 5):
    return config_results(method, _take(test_feats, view.query_rows), view.query_labels,
                          _take(test_feats, view.gallery_rows), view.gallery_labels, configs, k)


def mean_map5(method, feats, view: NovelView, configs=CONFIGURATIONS) -> tuple:
    """({config: MAP@5 over the enrolled objects' queries}, their mean): the
    validation score every selection of the protocol uses (K = 5)."""
    known = ~view.unknown
    q = _take(feats["test"], view.query_rows[known])
    g = _take(feats["train"], view.gallery_rows)
    per = {}
    for c in configs:
        qs, rs = parse_config(c)
        ap5, _ = per_query_ap(method.embed(q, qs, c), view.query_labels[known], method.embed(g, rs, c), view.gallery_labels,
                              full=False)
        per[c] = float(ap5.mean())
    return per, float(np.mean(list(per.values())))


def save_results(path: Path, results: dict, view=None):
    """One .npz of per-query arrays: "<config>|<field>" plus the view's labels and unknown mask."""
    arrays = {f"{c}|{f}": v for c, r in results.items() for f, v in r.items()}
    if view is not None:
        arrays["query_labels"] = view.query_labels
        if hasattr(view, "unknown"):
            arrays["unknown"] = view.unknown
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)


def load_results(path: Path) -> tuple:
    z = np.load(path)
    out = {}
    for key in z.files:
        if "|" in key:
            c, f = key.split("|")
            out.setdefault(c, {})[f] = z[key]
    extra = {k: z[k] for k in z.files if "|" not in k}
    return out, extra
