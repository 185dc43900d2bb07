"""The closed-form CCA against scikit-learn's iterative CCA."""
import numpy as np

from vatcmr_train.baselines import ClosedFormCCA


def test_closed_form_cca_matches_sklearn():
    from sklearn.cross_decomposition import CCA
    rng = np.random.default_rng(0)
    z = rng.normal(size=(800, 3))
    x = z @ rng.normal(size=(3, 10)) + 0.5 * rng.normal(size=(800, 10))
    y = z @ rng.normal(size=(3, 8)) + 0.5 * rng.normal(size=(800, 8))
    ours = ClosedFormCCA(3, reg=0.0).fit(x, y)
    xs, ys = ours.transform(x, y)
    corr = [abs(np.corrcoef(xs[:, i], ys[:, i])[0, 1]) for i in range(3)]
    assert np.allclose(corr, ours.corr, atol=1e-6)
    sk = CCA(3, max_iter=5000, tol=1e-10, scale=False).fit(x, y)
    a, b = sk.transform(x, y)
    sk_corr = [abs(np.corrcoef(a[:, i], b[:, i])[0, 1]) for i in range(3)]
    assert np.allclose(corr, sk_corr, atol=1e-3)
    assert corr[0] > 0.8  # the shared latent is found
