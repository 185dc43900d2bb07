"""Loader: decoding, resizing, resampling, caching, normalisation."""
import numpy as np
import pytest

from vatcmr import data as D
from vatcmr_train import tensors as T
from vatcmr.constants import Preset

from fakedata import make_fake_dataset, write_wav


def test_cache_and_batches(tmp_path, monkeypatch):
    monkeypatch.setattr(T, "CACHE_ROOT", tmp_path / "cache")
    root = make_fake_dataset(tmp_path / "ds", n=(3, 1, 1), size=40, sr=8000)
    p = Preset("t", 32, 16000, 8000, "small", "small", 4)
    t = T.load_tensors(root, p, workers=1)
    assert t["train"].n == 60 and t["val"].n == 20 and t["test"].n == 20
    assert t["train"].vision.shape == (60, 32, 32, 3)
    assert t["train"].audio.shape == (60, 8000)
    assert (np.diff(t["train"].labels) >= 0).all()
    b = t.batch(t["train"], np.arange(5))
    assert b["vision"].shape == (5, 3, 32, 32) and b["audio"].shape == (5, 1, 8000)
    # 0.3 s at 8 kHz resampled to 16 kHz = 4800 samples, then zero padding
    a = t["train"].audio[0]
    assert np.abs(a[:4700]).max() > 0.1 and np.abs(a[4810:]).max() == 0
    # normalisation: the train split is roughly standardised per channel
    x = t.batch(t["train"], np.arange(60), ("vision",))["vision"].numpy()
    assert np.abs(x.mean(axis=(0, 2, 3))).max() < 0.2
    # the second load hits the cache (same directory, no rebuild)
    assert T.load_tensors(root, p, workers=1).dir == t.dir


def test_prepare_audio_resample_and_pad():
    sr = 8000
    x = np.sin(2 * np.pi * 440 * np.arange(sr) / sr).astype(np.float32)
    y = D.prepare_audio(x, sr, 44100, 50000)
    assert y.shape == (50000,) and np.abs(y[44200:]).max() == 0
    # frequency is preserved by resampling
    spec = np.abs(np.fft.rfft(y[:44100]))
    assert abs(np.argmax(spec) - 440) <= 1


def test_wav_reader(tmp_path):
    write_wav(tmp_path / "a.wav", np.array([0.0, 0.5, -0.5]), 44100)
    x, sr = D.read_wav(tmp_path / "a.wav")
    assert sr == 44100 and np.allclose(x, [0.0, 0.5, -0.5], atol=1e-4)


def test_missing_files_are_typed_errors(tmp_path):
    with pytest.raises(D.DatasetError):
        D.read_samples(tmp_path)
    with pytest.raises(D.DatasetError):
        D.manifest_sha256(tmp_path)
    (tmp_path / "samples.csv").write_text("split,object\ntrain,x\n")
    with pytest.raises(D.DatasetError):
        D.read_samples(tmp_path)


def test_labels_are_checked_against_the_manifests_objects(tmp_path):
    # A procedural catalogue has as many objects as it was asked for.
    root = make_fake_dataset(tmp_path / "d", n=(1, 0, 1), size=16, duration=0.05, n_objects=25)
    assert max(s.label for s in D.read_samples(root)) == 24
    csv_path = root / "samples.csv"
    csv_path.write_text(csv_path.read_text().replace("\ntest,obj24,24,", "\ntest,obj24,25,"))
    with pytest.raises(D.DatasetError, match="label 25 out of range for the manifest's 25 objects"):
        D.read_samples(root)
