"""Per-query AP@5 and the paired bootstrap behind results/paired.json."""
import numpy as np

from vatcmr.metrics import ap_at_k, retrieval_map
from vatcmr_train.paired import paired_bootstrap, verdict


def test_per_query_ap_matches_a_naive_ranking():
    rng = np.random.default_rng(0)
    g, gl = rng.standard_normal((300, 8)).astype(np.float32), rng.integers(0, 4, 300)
    q, ql = rng.standard_normal((40, 8)).astype(np.float32), rng.integers(0, 4, 40)
    ap = ap_at_k(q, ql, g, gl)
    assert ap.shape == (40,)
    for i in range(40):
        rel = gl[np.argsort(((g - q[i]) ** 2).sum(1), kind="stable")[:5]] == ql[i]
        want = sum(rel[:j + 1].sum() / (j + 1) for j in range(5) if rel[j]) / 5
        assert abs(ap[i] - want) < 1e-9
    assert abs(ap.mean() - retrieval_map(q, ql, g, gl, k=5, full=False)[0]) < 1e-12


def test_bootstrap_separates_a_real_difference_from_noise():
    rng = np.random.default_rng(1)
    base = rng.random(4000)
    better = np.minimum(base + 0.05, 1.0)
    diff, lo, hi = paired_bootstrap(better, base, n_boot=2000)
    assert lo > 0 and verdict(lo, hi) == "win"
    assert lo <= diff <= hi
    noisy = base + rng.normal(0, 0.05, 4000)  # no systematic difference
    _, lo, hi = paired_bootstrap(noisy, base, n_boot=2000)
    assert lo < 0 < hi and verdict(lo, hi) == "tie"
    _, lo, hi = paired_bootstrap(base, better, n_boot=2000)
    assert verdict(lo, hi) == "loss"


def test_the_saved_baseline_ap_is_used_only_for_the_features_it_was_trained_on(tmp_path):
    from vatcmr_train.baselines import load_objectfolder_ap, save_objectfolder_ap
    feats = tmp_path / "features_shared.npz"
    np.savez(feats, train_vision=np.ones((3, 2), np.float32))
    assert load_objectfolder_ap(feats) is None  # nothing saved yet
    ap = {"vision->touch": np.array([1.0, 0.5, 0.0]), "touch+audio->vision": np.array([0.2, 1.0, 1.0])}
    save_objectfolder_ap(feats, ap)
    got = load_objectfolder_ap(feats)
    assert set(got) == set(ap) and all(np.array_equal(got[c], ap[c]) for c in ap)
    np.savez(feats, train_vision=np.zeros((3, 2), np.float32))  # new features: the saved AP is stale
    assert load_objectfolder_ap(feats) is None
