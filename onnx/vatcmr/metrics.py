"""Retrieval metrics: MAP@5 (the paper's) and full-ranking mAP (ObjectFolder's).

Ranking: gallery items sorted by Euclidean distance to the query, ascending.
Relevant: gallery item with the same object label as the query.

AP@k (the paper's MAP@5, as in the reference evaluation.py and Rasiwasia et al.):
    AP@k = 1/min(k, R) * sum_{i=1..k} rel_i * P@i,   P@i = (#relevant in top i) / i
where R is the number of relevant gallery items. With R >= k (always the case
here: every object has hundreds of gallery samples) the normaliser is k, so a
query whose top-5 is all relevant scores 1 and one with only the 1st relevant
scores 0.2.
Full-ranking AP: 1/R * sum_{i=1..|G|} rel_i * P@i.
MAP = mean of AP over all queries.
"""
from __future__ import annotations

import numpy as np
import torch


def _sq_dist(q: torch.Tensor, g: torch.Tensor, g2: torch.Tensor) -> torch.Tensor:
    q2 = (q * q).sum(1, keepdim=True)
    return (q2 + g2[None, :] - 2.0 * q @ g.T).clamp_min_(0)


def stable_order(d: torch.Tensor) -> torch.Tensor:
    """Row-wise argsort of non-negative float32 distances, ties by gallery index:
    exactly torch.argsort(d, dim=1, stable=True), ~10x faster on one core. The
    float32 bit pattern of a non-negative float orders like the float, so one
    int64 sort of (bits << 32 | index) gives the stable order."""
    bits = (d.numpy().astype(np.float32, copy=False) + np.float32(0.0)).view(np.int32)  # -0.0 -> +0.0
    key = (bits.astype(np.int64) << 32) | np.arange(d.shape[1], dtype=np.int64)
    key.sort(axis=1)
    return torch.from_numpy(key & 0xFFFFFFFF)


@torch.no_grad()
def retrieval_map(query, query_labels, gallery, gallery_labels, k: int = 5, full: bool = True, chunk: int = 512,
                  dtype=np.float32):
    """Returns (MAP@k, full mAP or None). Inputs: arrays [Nq, D], [Nq], [Ng, D], [Ng]."""
    ap_k, ap_full = per_query_ap(query, query_labels, gallery, gallery_labels, k, full, chunk, dtype)
    return float(ap_k.mean()), (float(ap_full.mean()) if full else None)


def ap_at_k(query, query_labels, gallery, gallery_labels, k: int = 5):
    """Per-query AP@k (the paper's normaliser min(k, R)), Euclidean ranking: array [Nq]."""
    return per_query_ap(query, query_labels, gallery, gallery_labels, k, full=False)[0]


def _checked(query, query_labels, gallery, gallery_labels, dtype):
    """Embeddings (in `dtype`) and labels as tensors, their shapes checked."""
    q = torch.as_tensor(np.asarray(query, dtype=dtype))
    g = torch.as_tensor(np.asarray(gallery, dtype=dtype))
    ql = torch.as_tensor(np.asarray(query_labels))
    gl = torch.as_tensor(np.asarray(gallery_labels))
    if q.ndim != 2 or g.ndim != 2 or q.shape[1] != g.shape[1]:
        raise ValueError(f"bad shapes {tuple(q.shape)} / {tuple(g.shape)}")
    if len(ql) != len(q) or len(gl) != len(g):
        raise ValueError("labels do not match embeddings")
    return q, ql, g, gl


@torch.no_grad()
def per_query_ap(query, query_labels, gallery, gallery_labels, k: int = 5, full: bool = True, chunk: int = 512,
                 dtype=np.float32):
    """(AP@k per query, full-ranking AP per query or None), float64 arrays [Nq]."""
    # distances in `dtype` (float32: ranking only; near-ties may order differently
    # from float64), precision sums in float64
    q, ql, g, gl = _checked(query, query_labels, gallery, gallery_labels, dtype)
    k = min(k, len(g))
    g2 = (g * g).sum(1)
    counts = torch.bincount(gl, minlength=int(max(gl.max(), ql.max())) + 1)
    ap_k, ap_full = [], []
    ranks_k = torch.arange(1, k + 1, dtype=torch.float64)
    ranks_all = torch.arange(1, len(g) + 1, dtype=torch.float64)
    for s in range(0, len(q), chunk):
        d = _sq_dist(q[s:s + chunk], g, g2)
        lab = ql[s:s + chunk]
        R = counts[lab].to(torch.float64)
        if full:
            order = stable_order(d) if d.dtype == torch.float32 else torch.argsort(d, dim=1, stable=True)
            rel = (gl[order] == lab[:, None]).to(torch.float64)
            prec = rel.cumsum(1) / ranks_all
            ap_full.append(torch.where(R > 0, (prec * rel).sum(1) / R.clamp_min(1), torch.zeros_like(R)))
            relk = rel[:, :k]
        else:
            _, idx = torch.topk(d, k, dim=1, largest=False, sorted=True)
            relk = (gl[idx] == lab[:, None]).to(torch.float64)
        preck = relk.cumsum(1) / ranks_k
        denom = torch.clamp(torch.minimum(R, torch.tensor(float(k))), min=1)
        ap_k.append(torch.where(R > 0, (preck * relk).sum(1) / denom, torch.zeros_like(R)))
    return torch.cat(ap_k).numpy(), (torch.cat(ap_full).numpy() if full else None)


@torch.no_grad()
def per_query_results(query, query_labels, gallery, gallery_labels, k: int = 5, chunk: int = 512):
    """Per query (float64 arrays [Nq]): AP@k (paper normaliser min(k, R)), AP@k
    with the reference normaliser min(k, |G|), hit at rank 1, full-ranking AP,
    the nearest Euclidean distance, and the margin from it to the nearest item
    of another object (inf when the gallery holds one object). Ranked in
    float32 chunks with `stable_order`, as `per_query_ap` ranks."""
    q, ql, g, gl = _checked(query, query_labels, gallery, gallery_labels, np.float32)
    g2 = (g * g).sum(1)
    counts = torch.bincount(gl, minlength=int(max(gl.max(), ql.max())) + 1)
    ranks = torch.arange(1, len(g) + 1, dtype=torch.float64)
    parts = {n: [] for n in ("ap_k", "ap_k_ref", "hit_1", "ap", "nearest", "margin")}
    for s in range(0, len(q), chunk):
        d = _sq_dist(q[s:s + chunk], g, g2)
        lab = ql[s:s + chunk]
        order = stable_order(d)
        rel = (gl[order] == lab[:, None]).to(torch.float64)
        R = counts[lab].to(torch.float64)
        prec_rel = rel.cumsum(1) / ranks * rel
        top = prec_rel[:, :k].sum(1)
        parts["ap_k"].append(torch.where(R > 0, top / torch.clamp(torch.minimum(R, torch.tensor(float(k))), min=1), torch.zeros_like(R)))
        parts["ap_k_ref"].append(top / max(min(k, len(g)), 1))
        parts["hit_1"].append(rel[:, 0])
        parts["ap"].append(torch.where(R > 0, prec_rel.sum(1) / R.clamp_min(1), torch.zeros_like(R)))
        dist = d.to(torch.float64).sqrt()
        first = order[:, 0]
        nearest = dist.gather(1, first[:, None])[:, 0]
        other = torch.where(gl[None, :] != gl[first][:, None], dist, torch.tensor(float("inf"), dtype=torch.float64)).min(1).values
        parts["nearest"].append(nearest)
        parts["margin"].append(other - nearest)
    return {n: torch.cat(v).numpy() for n, v in parts.items()}


def auroc(known, unknown) -> float:
    """P(known score > unknown score) + P(tie)/2, over all pairs (higher = more known)."""
    k, u = np.asarray(known, np.float64)[:, None], np.asarray(unknown, np.float64)[None, :]
    if k.size == 0 or u.size == 0:
        return float("nan")
    return float(((k > u).sum() + 0.5 * (k == u).sum()) / (k.size * u.size))


def fpr_at_95_tpr(known, unknown) -> float:
    """Share of unknown scores >= the highest threshold accepting >= 95% of known."""
    k = np.sort(np.asarray(known, np.float64))[::-1]
    u = np.asarray(unknown, np.float64)
    if k.size == 0 or u.size == 0:
        return float("nan")
    t = k[min(max(int(np.ceil(0.95 * k.size)), 1), k.size) - 1]
    return float((u >= t).mean())
