"""The open-world protocol's selection and clustered statistics, against naive re-implementations."""
import numpy as np
import pytest

from vatcmr.data import Sample
from vatcmr_train import protocol as P


def catalogue(n_objects=6, train=5, test=3):
    return [Sample(split, f"s1_{o:04d}", o, i) for o in range(n_objects)
            for split, n in (("train", train), ("test", test)) for i in range(n)]


def test_enrolment_takes_the_first_k_train_samples_and_holds_out_the_last_objects():
    samples = catalogue()
    held = P.held_out_objects(samples, 2)
    assert held == {"s1_0004", "s1_0005"}
    gallery, queries, unknown = P.enrolment(samples, 3, held)
    assert sorted({(s.obj, s.index) for s in gallery}) == [(f"s1_{o:04d}", i) for o in range(4) for i in range(3)]
    assert len(queries) == 18 and unknown.sum() == 6
    assert all((s.obj in held) == u for s, u in zip(queries, unknown))
    with pytest.raises(ValueError, match="fewer than 6 train samples"):
        P.enrolment(samples, 6)
    with pytest.raises(ValueError, match="leaves no gallery"):
        P.held_out_objects(samples, 6)


def naive_clustered_means(values, objects, n_resamples, seed):
    """Resample objects, concatenate their queries, take the plain mean."""
    ids = np.unique(objects)
    draws = np.random.default_rng(seed).integers(0, len(ids), size=(n_resamples, len(ids)))
    return np.array([np.concatenate([values[objects == ids[j]] for j in row]).mean() for row in draws])


def test_clustered_mean_matches_the_naive_resampling():
    rng = np.random.default_rng(3)
    objects = np.repeat(np.arange(8), rng.integers(2, 9, size=8))
    values = rng.random(objects.size) + 0.3 * (objects % 3)
    got = P.clustered_mean(values, objects, n_resamples=300, seed=5)
    stats = naive_clustered_means(values, objects, 300, 5)
    lo, hi = np.quantile(stats, [0.025, 0.975])
    assert got["value"] == pytest.approx(values.mean())
    assert got["lo"] == pytest.approx(lo) and got["hi"] == pytest.approx(hi)


def test_the_interval_reflects_objects_not_queries():
    # Two objects, each internally constant: many queries do not narrow the
    # interval, because only two clusters were observed.
    objects = np.repeat([0, 1], 500)
    values = np.where(objects == 0, 0.0, 1.0)
    r = P.clustered_mean(values, objects, n_resamples=500)
    assert r["lo"] == 0.0 and r["hi"] == 1.0


def test_paired_difference_counts_only_when_the_interval_excludes_zero():
    objects = np.repeat(np.arange(20), 10)
    a = np.full(200, 0.8)
    assert P.paired_difference(a, a, objects)["excludes_zero"] is False
    better = a + 0.05 + 0.01 * np.random.default_rng(0).standard_normal(200)
    d = P.paired_difference(better, a, objects)
    assert d["excludes_zero"] and d["lo"] > 0
    assert P.seed_mean([a, better], objects)["value"] == pytest.approx((a.mean() + better.mean()) / 2)


def test_clustered_open_set_brackets_the_point_estimate():
    rng = np.random.default_rng(1)
    ko, uo = np.repeat(np.arange(10), 5), np.repeat(np.arange(4), 5)
    ks, us = rng.normal(1.0, 1.0, ko.size), rng.normal(-1.0, 1.0, uo.size)
    r = P.clustered_open_set(ks, ko, us, uo, n_resamples=200)
    for key in ("auroc", "fpr_at_95_tpr"):
        assert r[key]["lo"] <= r[key]["value"] <= r[key]["hi"]
    assert r["auroc"]["value"] > 0.8
