"""Smoke configuration: train (1 epoch per CE stage, 2 triplet epochs) -> export -> parity.

Uses the small dataset ($VAT_CMR_SMOKE_DATA, else $VAT_CMR_CACHE/data/small) when
present, otherwise a generated fake dataset in the same layout.
"""
import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pytest

from fakedata import make_fake_dataset
from vatcmr.paths import cache_path

SMALL = cache_path("VAT_CMR_SMOKE_DATA", "data/small")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("smoke")
    os.environ["VAT_CMR_TENSOR_CACHE"] = str(tmp / "cache")
    from vatcmr_train import tensors as T
    T.CACHE_ROOT = tmp / "cache"
    data = SMALL if (SMALL / "manifest.json").is_file() else make_fake_dataset(tmp / "fake", n=(10, 3, 3), size=64, sr=44100, duration=1.0)
    from vatcmr_train import train, export
    run = tmp / "run"
    res = train.main(["--data", str(data), "--run", str(run), "--preset", "robot", "--pre-epochs", "1",
                      "--ce-epochs", "1", "--triplet-epochs", "2", "--batch", "16", "--max-train", "300",
                      "--bundles", "vt,ta", "--workers", "1", "--triplet-mining", "batch-hard"])
    models = tmp / "models"
    bjs = export.main(["--run", str(run), "--data", str(data), "--out", str(models)])
    return data, run, res, models, bjs


def test_training_resumes_without_retraining(smoke):
    data, run, res, _, _ = smoke
    from vatcmr_train import train
    log_before = (run / "train.log").read_text().count("epoch 0:")
    res2 = train.main(["--data", str(data), "--run", str(run), "--preset", "robot", "--pre-epochs", "1",
                       "--ce-epochs", "1", "--triplet-epochs", "2", "--batch", "16", "--max-train", "300",
                       "--bundles", "vt,ta", "--workers", "1", "--triplet-mining", "batch-hard"])
    assert (run / "train.log").read_text().count("epoch 0:") == log_before  # nothing retrained
    assert res2["bundles"]["vt"]["test"] == res["bundles"]["vt"]["test"]


def test_bundle_contract(smoke):
    data, run, res, models, bjs = smoke
    for b in ("vt", "ta"):
        d = models / f"robot_{b}"
        bj = json.loads((d / "bundle.json").read_text())
        assert bj["format_version"] == 1 and bj["feature_dim"] == 200 and bj["embedding_dim"] == 200
        assert bj["encoders"]["vision"]["input_shape"] == [1, 3, 64, 64]
        assert bj["encoders"]["audio"]["input_shape"] == [1, 1, 44100]
        assert len(bj["configurations"]) == 4 and set(bj["map"]) == set(bj["configurations"])
        assert bj["dataset_manifest_sha256"] == hashlib.sha256((Path(data) / "manifest.json").read_bytes()).hexdigest()
        for f, h in bj["files_sha256"].items():
            assert hashlib.sha256((d / f).read_bytes()).hexdigest() == h
        assert max(bj["parity_max_abs"].values()) <= 1e-4
        for f in bj["files_sha256"]:
            assert (d / f).stat().st_size < 8 * 2**20


def test_onnx_chain_reproduces_evaluation_embeddings(smoke):
    """ORT encoders -> fusion -> projector equals the embeddings the evaluation ranks."""
    import onnxruntime as ort
    import torch
    from vatcmr.constants import BUNDLE_PAIRS, PRESETS
    from vatcmr_train.tensors import load_tensors
    from vatcmr_train.stages import BundleHead, embed_split
    data, run, res, models, _ = smoke
    d = models / "robot_vt"
    sess = {k: ort.InferenceSession(str(d / f"{k}.onnx"), providers=["CPUExecutionProvider"])
            for k in ("vision", "touch", "audio", "fusion", "projector")}
    t = load_tensors(data, PRESETS["robot"], workers=1)
    feats = np.load(run / "features_shared.npz")
    head = BundleHead(BUNDLE_PAIRS["vt"])
    head.load_state_dict(torch.load(run / "head_vt.pt"))
    ref_fused = embed_split(head, {"vision": feats["test_vision"][:3], "touch": feats["test_touch"][:3]},
                            ("vision", "touch"))
    ref_audio = embed_split(head, {"audio": feats["test_audio"][:3]}, ("audio",))
    for i in range(3):
        x = t.batch(t["test"], [i])
        f = {m: sess[m].run(None, {"input": x[m].numpy()})[0] for m in ("vision", "touch", "audio")}
        fused = sess["fusion"].run(None, {"a": f["vision"], "b": f["touch"]})[0]
        e_f = sess["projector"].run(None, {"feature": fused})[0]
        e_a = sess["projector"].run(None, {"feature": f["audio"]})[0]
        assert np.abs(e_f - ref_fused[i]).max() < 1e-4
        assert np.abs(e_a - ref_audio[i]).max() < 1e-4
        assert abs(np.linalg.norm(e_f) - 1) < 1e-5


def test_a_fine_tuned_bundle_exports_its_own_query_encoder(smoke):
    """finetune.py -> a run whose ta bundle carries its fine-tuned vision encoder (and only that
    bundle changes); export writes that encoder, the shipped head and its measured MAP."""
    import onnxruntime as ort
    import torch
    from vatcmr.constants import PRESETS
    from vatcmr_train.tensors import load_tensors
    from vatcmr.model import make_encoder
    from vatcmr_train import export, finetune
    data, run, res, models, _ = smoke
    ft = run.parent / "run_ft"
    out = finetune.main(["--data", str(data), "--from", str(run), "--run", str(ft), "--bundles", "ta",
                         "--epochs", "1", "--batch", "16", "--anchors", "64"])
    ta, vt = out["bundles"]["ta"], out["bundles"]["vt"]
    assert ta["encoder_set"] == "ft_ta" and ta["finetuned"] == ["vision"] and len(ta["finetune_history"]) == 1
    assert ta["init_test"] == res["bundles"]["ta"]["test"] and set(ta["test"]) == set(ta["init_test"])
    assert vt == res["bundles"]["vt"] and (ft / "head_vt.pt").read_bytes() == (run / "head_vt.pt").read_bytes()
    st = torch.load(ft / "encoders_ft_ta.pt", weights_only=False)
    shared = torch.load(run / "encoders_shared.pt", weights_only=False)
    for m in ("touch", "audio"):  # only the query encoder may change
        assert all(torch.equal(st[m][k], shared[m][k]) for k in shared[m])
    with pytest.raises(SystemExit, match="must differ"):
        finetune.main(["--data", str(data), "--from", str(run), "--run", str(run)])
    bj = export.main(["--run", str(ft), "--data", str(data), "--out", str(ft / "models"), "--bundles", "ta"])["ta"]
    assert bj["map"] == {c: ta["test"][c] for c in bj["configurations"]}
    enc = make_encoder("vision", PRESETS["robot"])
    enc.load_state_dict(st["vision"])
    enc.eval()
    t = load_tensors(data, PRESETS["robot"], workers=1)
    x = t.batch(t["test"], [0, 1])["vision"]
    sess = ort.InferenceSession(str(ft / "models" / "robot_ta" / "vision.onnx"), providers=["CPUExecutionProvider"])
    with torch.no_grad():
        want = enc(x).numpy()
    got = np.concatenate([sess.run(None, {"input": x[i:i + 1].numpy()})[0] for i in range(2)])
    assert np.abs(got - want).max() < 1e-4


def test_heads_cover_the_training_catalogue(tmp_path):
    """A procedural training catalogue is not 20 objects: the cross-entropy heads
    have one output per object of the dataset's manifest."""
    os.environ["VAT_CMR_TENSOR_CACHE"] = str(tmp_path / "cache")
    from vatcmr_train import tensors as T
    T.CACHE_ROOT = tmp_path / "cache"
    data = make_fake_dataset(tmp_path / "fake27", n=(2, 1, 1), size=64, sr=44100, duration=1.0, n_objects=27)
    from vatcmr_train import train
    import torch
    run = tmp_path / "run"
    train.main(["--data", str(data), "--run", str(run), "--preset", "robot", "--pre-epochs", "1", "--batch", "16",
                "--workers", "1", "--only", "pre_vision"])
    head = torch.load(run / "pre_vision.pt", weights_only=False)["modules"]["head"]
    assert head["weight"].shape == (27, 200)


def test_ce_epochs_are_selected_on_validation_objects(tmp_path):
    """--select-on: every CE epoch is scored by kNN MAP@5 of its features on a
    novel catalogue (which has no val split), and the kept epoch is the best one there."""
    os.environ["VAT_CMR_TENSOR_CACHE"] = str(tmp_path / "cache")
    from vatcmr_train import tensors as T
    T.CACHE_ROOT = tmp_path / "cache"
    data = make_fake_dataset(tmp_path / "train", n=(3, 1, 1), size=64, sr=44100, duration=1.0, n_objects=8)
    novel = make_fake_dataset(tmp_path / "novel", n=(5, 0, 3), size=64, sr=44100, duration=1.0, n_objects=6, seed=1)
    from vatcmr_train import train
    import torch
    run = tmp_path / "run"
    train.main(["--data", str(data), "--run", str(run), "--preset", "robot", "--pre-epochs", "3", "--batch", "8",
                "--workers", "1", "--only", "pre_vision", "--select-on", str(novel)])
    st = torch.load(run / "pre_vision.pt", weights_only=False)
    scores = [h["val_objects_map5"] for h in st["history"]]
    assert len(scores) == 3 and all(0.0 <= x <= 1.0 for x in scores) and all("val_acc" in h for h in st["history"])
    assert st["best"]["epoch"] == int(np.argmax(scores))


def test_joint_models_start_from_the_pretrained_image_encoders_and_select_on_validation_objects(tmp_path, monkeypatch):
    """Amendment 14: `--dominant joint --only joint --init-from RUN` starts each joint
    model's vision and touch encoders from RUN's pre_vision/pre_touch (not from a
    random initialisation) and keeps the epoch with the best mean validation-object
    kNN MAP@5 over the three encoders."""
    os.environ["VAT_CMR_TENSOR_CACHE"] = str(tmp_path / "cache")
    from vatcmr_train import tensors as T
    T.CACHE_ROOT = tmp_path / "cache"
    data = make_fake_dataset(tmp_path / "train", n=(3, 1, 1), size=64, sr=44100, duration=1.0, n_objects=8)
    novel = make_fake_dataset(tmp_path / "novel", n=(5, 0, 3), size=64, sr=44100, duration=1.0, n_objects=6, seed=1)
    from vatcmr_train import train
    import torch
    common = ["--data", str(data), "--preset", "robot", "--pre-epochs", "1", "--batch", "8", "--workers", "1"]
    train.main(common + ["--run", str(tmp_path / "sep"), "--only", "pre_vision,pre_touch"])
    seen = {}
    real = train.train_joint

    def spy(tensors, rd, q, encoders, *args, **kwargs):
        seen.update({m: {k: v.clone() for k, v in encoders[m].state_dict().items()} for m in ("vision", "touch")})
        return real(tensors, rd, q, encoders, *args, **kwargs)
    monkeypatch.setattr(train, "train_joint", spy)
    run = tmp_path / "joint"
    train.main(common + ["--run", str(run), "--dominant", "joint", "--ce-epochs", "2", "--bundles", "vt",
                         "--only", "joint", "--init-from", str(tmp_path / "sep"), "--select-on", str(novel)])
    for m in ("vision", "touch"):
        pre = torch.load(tmp_path / "sep" / f"pre_{m}.pt", weights_only=False)["modules"]["encoder"]
        assert all(torch.equal(seen[m][k], pre[k]) for k in pre), m
    st = torch.load(run / "joint_audio.pt", weights_only=False)
    scores = [h["val_objects_map5"] for h in st["history"]]
    assert len(scores) == 2 and all(0.0 <= x <= 1.0 for x in scores)
    assert st["best"]["epoch"] == int(np.argmax(scores))
    assert not (run / "head_vt.pt").exists()   # --only: the triplet stage is ow_bench's
