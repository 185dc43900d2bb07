"""The fast retrieval metric against a naive per-query reference implementation."""
import numpy as np
import pytest

from vatcmr.metrics import retrieval_map


def naive_ap_at_k(dists, rel, k):
    order = np.argsort(dists, kind="stable")
    r = rel[order]
    hits, score = 0, 0.0
    for i in range(k):
        if r[i]:
            hits += 1
            score += hits / (i + 1)
    return score / min(k, rel.sum()) if rel.sum() else 0.0


def naive_ap_full(dists, rel):
    order = np.argsort(dists, kind="stable")
    r = rel[order]
    hits, score = 0, 0.0
    for i in range(len(r)):
        if r[i]:
            hits += 1
            score += hits / (i + 1)
    return score / rel.sum() if rel.sum() else 0.0


def naive_map(q, ql, g, gl, k=5):
    a5, af = [], []
    for i in range(len(q)):
        d = np.linalg.norm(g - q[i], axis=1)
        rel = gl == ql[i]
        a5.append(naive_ap_at_k(d, rel, k))
        af.append(naive_ap_full(d, rel))
    return np.mean(a5), np.mean(af)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fast_matches_naive(seed):
    rng = np.random.default_rng(seed)
    centers = rng.normal(size=(6, 8))
    gl = rng.integers(0, 6, 300)
    ql = rng.integers(0, 6, 57)
    g = centers[gl] + rng.normal(scale=1.2, size=(300, 8))
    q = centers[ql] + rng.normal(scale=1.2, size=(57, 8))
    fast5, fastf = retrieval_map(q, ql, g, gl, k=5, chunk=10, dtype=np.float64)
    n5, nf = naive_map(q, ql, g, gl)
    assert abs(fast5 - n5) < 1e-9
    assert abs(fastf - nf) < 1e-9
    f32_5, f32_f = retrieval_map(q, ql, g, gl, k=5)   # float32 distances: near-ties only
    assert abs(f32_5 - n5) < 5e-3 and abs(f32_f - nf) < 1e-3
    topk_only, none = retrieval_map(q, ql, g, gl, k=5, full=False, dtype=np.float64)
    assert none is None and abs(topk_only - n5) < 1e-9
    assert 0.2 < n5 < 1.0  # informative but not perfect data: the test can fail


def test_known_values():
    # gallery on a line; query at 0 with label 1: ranking = labels [1,0,1,0,0,1]
    g = np.array([[0.1], [0.2], [0.3], [0.4], [0.5], [0.6]])
    gl = np.array([1, 0, 1, 0, 0, 1])
    q, ql = np.array([[0.0]]), np.array([1])
    m5, mf = retrieval_map(q, ql, g, gl, k=5)
    assert m5 == pytest.approx((1 / 1 + 2 / 3) / 3)      # R = 3 < 5: normalise by 3
    assert mf == pytest.approx((1 / 1 + 2 / 3 + 3 / 6) / 3)
    # perfect and worst rankings
    assert retrieval_map(g, gl, g, gl, k=1)[0] == pytest.approx(1.0)


def test_bad_shapes_raise():
    with pytest.raises(ValueError):
        retrieval_map(np.zeros((3, 4)), np.zeros(3, int), np.zeros((5, 3)), np.zeros(5, int))
    with pytest.raises(ValueError):
        retrieval_map(np.zeros((3, 4)), np.zeros(2, int), np.zeros((5, 4)), np.zeros(5, int))


def test_stable_order_equals_stable_argsort_with_ties():
    import torch
    from vatcmr.metrics import stable_order
    rng = np.random.default_rng(3)
    # few distinct values, exact zeros and a negative zero: many ties to break by index
    d = rng.integers(0, 4, size=(7, 300)).astype(np.float32) * np.float32(0.25)
    d[0, 5] = -0.0
    d[1] = rng.random(300, dtype=np.float32)
    d = torch.from_numpy(d)
    assert torch.equal(stable_order(d), torch.argsort(d, dim=1, stable=True))


def test_per_query_results_on_a_hand_worked_gallery():
    from vatcmr.metrics import per_query_results
    g = np.array([[0.0], [1.0], [5.0]])
    r = per_query_results(np.array([[0.2], [4.0]]), [0, 0], g, [0, 0, 1], k=5)
    assert r["hit_1"].tolist() == [1.0, 0.0]
    # Distances come from float32 embeddings, as the ranking does.
    assert abs(r["nearest"][0] - 0.2) < 1e-6 and abs(r["margin"][0] - 4.6) < 1e-5
    assert abs(r["ap_k"][0] - 1.0) < 1e-12 and abs(r["ap_k_ref"][0] - 2.0 / 3.0) < 1e-12


def test_auroc_and_fpr_at_95_tpr():
    from vatcmr.metrics import auroc, fpr_at_95_tpr
    assert auroc([2, 3], [0, 1]) == 1.0 and auroc([0], [1]) == 0.0 and auroc([1, 1], [1]) == 0.5
    known = np.arange(1, 21, dtype=float)
    assert fpr_at_95_tpr(known, [0, 1, 1.5, 2, 3]) == 2 / 5


def test_per_query_results_agree_with_per_query_ap():
    from vatcmr.metrics import per_query_ap, per_query_results
    rng = np.random.default_rng(4)
    g, q = rng.normal(size=(60, 8)), rng.normal(size=(25, 8))
    gl, ql = rng.integers(0, 6, 60), rng.integers(0, 6, 25)
    ap_k, ap = per_query_ap(q, ql, g, gl, k=5, chunk=7)
    r = per_query_results(q, ql, g, gl, k=5, chunk=7)
    assert np.allclose(r["ap_k"], ap_k) and np.allclose(r["ap"], ap)
