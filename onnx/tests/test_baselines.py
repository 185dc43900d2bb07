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


def test_touch_features_ignore_where_the_contact_lands():
    """The CCA touch input is a per-channel magnitude spectrum: the same gel
    pattern shifted across the pad gives the same features; another pattern does not."""
    from types import SimpleNamespace

    from vatcmr_train.baselines import raw_features
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, size=(64, 64, 3), dtype=np.uint8)
    other = rng.integers(0, 256, size=(64, 64, 3), dtype=np.uint8)
    touch = np.stack([img, np.roll(img, (17, -9), axis=(0, 1)), other])
    split = SimpleNamespace(n=3, touch=touch, vision=touch.copy(), audio=rng.normal(size=(3, 4096)).astype(np.float32))
    f = raw_features({"train": split}, "train")["touch"]
    assert f.shape == (3, 16 * 16 * 3)
    assert np.allclose(f[0], f[1], atol=1e-4)
    assert np.abs(f[0] - f[2]).max() > 0.1
