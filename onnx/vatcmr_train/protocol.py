"""The open-world protocol's sample selection and statistics (onnx/README.md,
"The open-world protocol"): which samples of a novel catalogue enrol and which
query, which objects are held out as unknowns, and intervals from a bootstrap
clustered by object (objects are resampled, not queries, because the errors
of a retrieval model cluster in a few objects).

Everything here works on per-query values and object ids, whatever method
produced them; `vatcmr.metrics.per_query_results` gives the per-query values.
"""
from __future__ import annotations

import numpy as np

from vatcmr.metrics import auroc, fpr_at_95_tpr

N_RESAMPLES = 2000
LEVEL = 0.95


def held_out_objects(samples, count: int) -> set:
    """The last `count` object ids, sorted (as `vat-cmr eval --unknown-objects`)."""
    ids = sorted({s.obj for s in samples})
    if count >= len(ids) and count > 0:
        raise ValueError(f"holding out {count} of {len(ids)} objects leaves no gallery")
    return set(ids[len(ids) - count:]) if count else set()


def enrolment(samples, k: int, held_out=frozenset()):
    """(gallery, queries, query_is_unknown): the `train` samples with index < k
    of every object not held out, and every `test` sample with a flag for the
    held-out ones."""
    if k < 1:
        raise ValueError("k must be at least 1")
    gallery = [s for s in samples if s.split == "train" and s.index < k and s.obj not in held_out]
    queries = [s for s in samples if s.split == "test"]
    per_object = {}
    for s in gallery:
        per_object[s.obj] = per_object.get(s.obj, 0) + 1
    short = sorted(o for o, n in per_object.items() if n < k)
    if short:
        raise ValueError(f"objects with fewer than {k} train samples: {short[:5]}")
    return gallery, queries, np.array([s.obj in held_out for s in queries])


def _resampled_objects(objects, n_resamples: int, seed: int):
    """[n_resamples, n_objects] indices into `objects`, drawn with replacement."""
    rng = np.random.default_rng(seed)
    return rng.integers(0, len(objects), size=(n_resamples, len(objects)))


def _interval(stats, point: float, level: float):
    lo, hi = np.quantile(np.asarray(stats, np.float64), [(1 - level) / 2, (1 + level) / 2])
    return {"value": float(point), "lo": float(lo), "hi": float(hi)}


def clustered_mean(values, query_objects, n_resamples: int = N_RESAMPLES, seed: int = 0, level: float = LEVEL):
    """Mean of per-query `values` with a percentile interval from resampling
    objects: each resample weights every query by how often its object was drawn."""
    values = np.asarray(values, np.float64)
    objects, inverse = np.unique(np.asarray(query_objects), return_inverse=True)
    draws = _resampled_objects(objects, n_resamples, seed)
    counts = np.zeros((n_resamples, len(objects)))
    np.add.at(counts, (np.repeat(np.arange(n_resamples), len(objects)), draws.ravel()), 1.0)
    weights = counts[:, inverse]
    stats = (weights * values).sum(1) / weights.sum(1)
    return _interval(stats, values.mean(), level)


def paired_difference(a, b, query_objects, n_resamples: int = N_RESAMPLES, seed: int = 0, level: float = LEVEL):
    """Mean of a - b over the same queries, clustered by object; `excludes_zero`
    says whether the difference counts."""
    out = clustered_mean(np.asarray(a, np.float64) - np.asarray(b, np.float64), query_objects, n_resamples, seed, level)
    out["excludes_zero"] = bool(out["lo"] > 0 or out["hi"] < 0)
    return out


def seed_mean(values_by_seed, query_objects, **kw):
    """The headline: per-query values averaged over training seeds, then the
    clustered interval of that seed-mean."""
    return clustered_mean(np.mean(np.asarray(values_by_seed, np.float64), axis=0), query_objects, **kw)


def clustered_open_set(known_scores, known_objects, unknown_scores, unknown_objects,
                       n_resamples: int = N_RESAMPLES, seed: int = 0, level: float = LEVEL):
    """AUROC and FPR at 95% TPR (scores: higher = more likely known) with
    intervals from resampling the known and the unknown objects."""
    ks, us = np.asarray(known_scores, np.float64), np.asarray(unknown_scores, np.float64)
    ko, uo = np.asarray(known_objects), np.asarray(unknown_objects)
    k_ids, u_ids = np.unique(ko), np.unique(uo)
    k_rows = [np.flatnonzero(ko == o) for o in k_ids]
    u_rows = [np.flatnonzero(uo == o) for o in u_ids]
    kd = _resampled_objects(k_ids, n_resamples, seed)
    ud = _resampled_objects(u_ids, n_resamples, seed + 1)
    stats = {"auroc": [], "fpr_at_95_tpr": []}
    for i in range(n_resamples):
        k = ks[np.concatenate([k_rows[j] for j in kd[i]])]
        u = us[np.concatenate([u_rows[j] for j in ud[i]])]
        stats["auroc"].append(auroc(k, u))
        stats["fpr_at_95_tpr"].append(fpr_at_95_tpr(k, u))
    return {"auroc": _interval(stats["auroc"], auroc(ks, us), level),
            "fpr_at_95_tpr": _interval(stats["fpr_at_95_tpr"], fpr_at_95_tpr(ks, us), level)}
