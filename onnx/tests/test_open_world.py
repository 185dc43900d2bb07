"""The open-world benchmark's views, token fusion, InfoNCE loss and the report's
resampled AUROC, against direct re-computations."""
import numpy as np
import pytest
import torch

from vatcmr.constants import PRESETS
from vatcmr.metrics import auroc
from vatcmr.model import AttentionFusion, TokenAttentionFusion, encoder_tokens, make_encoder
from vatcmr_train import open_world as W


class FakeSplit:
    def __init__(self, labels):
        self.labels = np.asarray(labels)
        self.n = len(self.labels)


class FakeTensors:
    """Rows sorted by label, `per` rows per object per split, object ids s1_0000..."""

    def __init__(self, n_objects, train, test):
        self.splits = {"train": FakeSplit(np.repeat(np.arange(n_objects), train)),
                       "test": FakeSplit(np.repeat(np.arange(n_objects), test))}
        # ids sorted differently from labels, as a catalogue may list them
        self.meta = {"objects": {f"s1_{(7 * o) % n_objects:04d}": o for o in range(n_objects)}}

    def __getitem__(self, s):
        return self.splits[s]


def test_rank_in_label_counts_within_each_label_and_refuses_unsorted_rows():
    assert W.rank_in_label([0, 0, 0, 1, 1, 3]).tolist() == [0, 1, 2, 0, 1, 0]
    with pytest.raises(ValueError, match="not sorted"):
        W.rank_in_label([1, 0])


def test_novel_view_enrols_the_first_k_and_holds_out_the_last_ids():
    t = FakeTensors(10, 5, 4)
    v = W.NovelView(t, 3, unknown_objects=2)
    ids = sorted(t.meta["objects"])
    assert v.held_out == {t.meta["objects"][i] for i in ids[-2:]}
    assert len(v.gallery_rows) == 8 * 3
    assert set(v.gallery_labels) == set(range(10)) - v.held_out
    assert all(r % 5 < 3 for r in v.gallery_rows)          # index within the object < k
    assert v.unknown.sum() == 2 * 4 and len(v.query_rows) == 40
    with pytest.raises(ValueError, match="fewer than 6"):
        W.NovelView(t, 6, unknown_objects=2)


def test_reference_view_splits_each_objects_test_samples_at_k():
    t = FakeTensors(4, 5, 30)
    v = W.ReferenceView(t, 5)
    assert len(v.gallery_rows) == 4 * 5 and len(v.query_rows) == 4 * 25
    assert not set(v.gallery_rows) & set(v.query_rows)


class Identity:
    @staticmethod
    def embed(feats, side, config=None):
        return np.mean([feats[m] for m in side], axis=0)


def test_mixed_gallery_adds_distractors_that_can_only_lower_the_scores():
    rng = np.random.default_rng(0)
    t = FakeTensors(6, 5, 4)
    centres = rng.normal(size=(6, 8))
    feats = {s: {m: (centres[t[s].labels] + 0.1 * rng.normal(size=(t[s].n, 8))).astype(np.float32)
                 for m in ("vision", "touch", "audio")} for s in ("train", "test")}
    v = W.NovelView(t, 5, unknown_objects=1)
    plain = W.novel_results(Identity, feats, v, configs=["vision->touch"])
    ref = FakeTensors(3, 5, 8)
    dfeats = {m: rng.normal(size=(ref["test"].n, 8)).astype(np.float32) for m in ("vision", "touch", "audio")}
    mixed = W.novel_results(Identity, feats, v, configs=["vision->touch"],
                            distractors=(dfeats, W.ReferenceView(ref, 5)))
    known = ~v.unknown
    assert plain["vision->touch"]["ap_k"][known].mean() > 0.9
    assert np.all(mixed["vision->touch"]["ap_k"] <= plain["vision->touch"]["ap_k"] + 1e-12)
    per, mean = W.mean_map5(Identity, feats, v, configs=["vision->touch"])
    assert mean == pytest.approx(plain["vision->touch"]["ap_k"][known].mean())


@pytest.mark.parametrize("modality,preset", [("vision", "robot"), ("audio", "robot"), ("audio", "robot-spectral")])
def test_token_means_are_the_pooled_features(modality, preset):
    torch.manual_seed(0)
    enc = make_encoder(modality, PRESETS[preset]).eval()
    x = torch.randn(2, 1, 44100) if modality == "audio" else torch.randn(2, 3, 64, 64)
    with torch.no_grad():
        tok = encoder_tokens(enc, x)
        assert tok.shape[1] == (8 if modality == "audio" else 16)
        assert torch.allclose(tok.mean(1), enc(x), atol=1e-5)


def test_token_fusion_attends_where_single_token_fusion_cannot():
    """Single-token attention is a function of a + b alone (softmax weight 1);
    over token sequences, moving mass between the two inputs changes the output."""
    torch.manual_seed(0)
    single, tokens = AttentionFusion().eval(), TokenAttentionFusion().eval()
    tokens.attention.load_state_dict(single.attention.state_dict())
    a, b, d = torch.randn(3, 200), torch.randn(3, 200), torch.randn(3, 200)
    with torch.no_grad():
        assert torch.allclose(single(a, b), single(a + d, b - d), atol=1e-5)
        ta, tb = torch.randn(3, 16, 200), torch.randn(3, 8, 200)
        assert not torch.allclose(tokens(ta, tb), tokens(ta + d[:, None], tb - d[:, None]), atol=1e-3)
        # with one token each it is the single-token fusion
        assert torch.allclose(tokens(a[:, None], b[:, None]), single(a, b), atol=1e-5)


def test_the_joint_row_embeds_each_configuration_with_its_query_modalitys_joint_model():
    """Amendment 14: a configuration of bundle b is embedded on the features of the
    joint model of b's query modality ("<query>/<modality>"), nothing else."""
    from vatcmr.constants import BUNDLE_PAIRS, bundle_configurations, third_modality
    from vatcmr_train.ow_bench import JointTripletMethod, TripletMethod
    from vatcmr_train.stages import BundleHead
    torch.manual_seed(0)
    heads = {b: BundleHead(pair).eval() for b, pair in BUNDLE_PAIRS.items()}
    rng = np.random.default_rng(0)
    feats = {f"{q}/{m}": rng.normal(size=(4, 200)).astype(np.float32)
             for q in ("vision", "touch", "audio") for m in ("vision", "touch", "audio")}
    joint, plain = JointTripletMethod(heads), TripletMethod(heads)
    for b, pair in BUNDLE_PAIRS.items():
        q = third_modality(pair)
        for c in bundle_configurations(pair):
            for side in ((q,), pair):
                want = plain.embed({m: feats[f"{q}/{m}"] for m in side}, side, c)
                assert np.allclose(joint.embed(feats, side, c), want), (c, side)
                other = next(o for o in ("vision", "touch", "audio") if o != q)
                assert not np.allclose(joint.embed(feats, side, c),
                                       plain.embed({m: feats[f"{other}/{m}"] for m in side}, side, c))


def test_infonce_loss_is_lower_for_aligned_pairs():
    from vatcmr_train.infonce import InfoNCEModel
    torch.manual_seed(0)
    model = InfoNCEModel(PRESETS["robot"], 0)
    z = torch.nn.functional.normalize(torch.randn(8, 200), dim=1)
    for m in model.enc:
        model.enc[m] = torch.nn.Identity()
        model.proj[m] = torch.nn.Identity()
    aligned = model.loss({"vision": z, "touch": z, "audio": z})
    shuffled = model.loss({"vision": z, "touch": z[torch.randperm(8)], "audio": z.flip(0)})
    assert aligned < shuffled
    assert aligned < np.log(8)


def test_supervised_contrast_is_infonce_on_distinct_labels_and_pulls_same_object_samples():
    """Amendment 15: with every label distinct the loss is InfoNCE's; it is SupCon's L_out
    (mean log-softmax over the positives); two samples of one object near each other across
    modalities lower it."""
    from vatcmr_train.infonce import InfoNCEModel, supervised_contrastive
    torch.manual_seed(0)
    model = InfoNCEModel(PRESETS["robot"], 0)
    for m in model.enc:
        model.enc[m] = torch.nn.Identity()
        model.proj[m] = torch.nn.Identity()
    z = torch.nn.functional.normalize(torch.randn(8, 200), dim=1)
    inp = {"vision": z, "touch": z.roll(1, 0), "audio": z.flip(0)}
    assert model.loss(inp, torch.arange(8)).item() == pytest.approx(model.loss(inp).item(), rel=1e-6)
    logits = torch.randn(6, 6)
    labels = torch.tensor([0, 0, 1, 2, 3, 4])
    pos = labels[:, None] == labels[None, :]
    want = -np.mean([torch.log_softmax(logits[i], 0)[pos[i]].mean().item() for i in range(6)])
    assert supervised_contrastive(logits, labels).item() == pytest.approx(want, rel=1e-6)
    # samples 0 and 1 are one object: moving 1's touch embedding onto 0's vision lowers the supervised loss only
    near = z.clone(); near[1] = z[0]
    far = z.clone(); far[1] = -z[0]
    y = torch.tensor([0, 0, 1, 2, 3, 4, 5, 6])
    sup = lambda t: supervised_contrastive(10 * z @ t.T, y).item()
    assert sup(near) < sup(far)


def test_resampled_auroc_point_is_auroc_and_resamples_match_a_direct_computation():
    from vatcmr_train.ow_report import _auroc_resampled
    rng = np.random.default_rng(1)
    kobj, uobj = np.repeat(np.arange(5), 4), np.repeat(np.arange(3), 3)
    known = np.round(rng.normal(1, 1, kobj.size), 1)
    unknown = np.round(rng.normal(0, 1, uobj.size), 1)      # rounded: ties occur
    dk, du = rng.integers(0, 5, (4, 5)), rng.integers(0, 3, (4, 3))
    got = _auroc_resampled(known, unknown, kobj, uobj, dk, du)
    assert got[0] == pytest.approx(auroc(known, unknown))
    for i in range(4):
        k = np.concatenate([known[kobj == j] for j in dk[i]])
        u = np.concatenate([unknown[uobj == j] for j in du[i]])
        assert got[i + 1] == pytest.approx(auroc(k, u))


def test_object_attributes_index_kinds_and_materials_and_take_quartiles(tmp_path):
    import json
    from vatcmr_train.ow_bench import object_attributes
    objs = [{"procedural": {"kind": k, "material": m}, "size_m": s, "thickness_m": w}
            for k, m, s, w in [("cup", "wood", 0.1, 0.004), ("box", "steel", 0.2, 0.002),
                               ("cup", "glass", 0.3, 0.001), ("vase", "wood", 0.4, 0.003)]]
    (tmp_path / "manifest.json").write_text(json.dumps({"objects": objs}))
    a = object_attributes(tmp_path)
    assert a[:, 0].tolist() == [1, 0, 1, 2]          # box, cup, vase sorted
    assert a[:, 1].tolist() == [2, 1, 0, 2]          # glass, steel, wood sorted
    assert a[:, 2].tolist() == [0, 1, 2, 3]          # size quartiles
    assert a[:, 3].tolist() == [3, 1, 0, 2]


def test_another_presets_runs_carry_its_name_and_an_unknown_one_is_refused():
    import os
    import subprocess
    import sys
    code = "from vatcmr_train import ow_bench as o; print(o.encoder_run('sep', 0).name, o.root().name, o.PRESET.audio_net)"
    run = lambda preset: subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                        env={**os.environ, "VAT_CMR_OW_TAG": "gc150", "VAT_CMR_OW_PRESET": preset})
    assert run("robot").stdout.split() == ["gc150_ow_sep_seed0", "ow_gc150", "small"]
    assert run("robot-spectral").stdout.split() == ["gc150_spectral_ow_sep_seed0", "ow_gc150_spectral", "spectral"]
    bad = run("robot-fast")
    assert bad.returncode != 0 and "VAT_CMR_OW_PRESET=robot-fast: no such preset" in bad.stderr


def test_the_features_stage_touches_test_catalogues_only_when_asked(monkeypatch, tmp_path):
    from vatcmr_train import ow_bench
    seen = []

    class Recorder:
        def sep(self, seed, cat, split):
            seen.append((seed, cat, split))

    monkeypatch.setattr(ow_bench, "Features", Recorder)
    monkeypatch.setattr(ow_bench, "root", lambda: tmp_path)
    ow_bench.main(["features", "--seeds", "0"])
    assert sorted({c for _, c, _ in seen}) == ["train", "val"]
    seen.clear()
    ow_bench.main(["features", "--seeds", "0,2", "--split", "test"])
    assert {c for _, c, _ in seen} == set(ow_bench.CATALOGUES) and {s for s, _, _ in seen} == {0, 2}


def test_the_shipped_models_are_the_best_methods_best_validation_seed(monkeypatch, tmp_path):
    """Amendment 12: the method with the best seed-mean validation score ships,
    as its seed with the best validation score."""
    import json
    from vatcmr.constants import CONFIGURATIONS
    from vatcmr_train import ow_report as R
    objs = np.repeat(np.arange(4), 3)

    def run(v):   # one seed's per-query results: every configuration scores v
        return ({c: {"ap_k": np.full(len(objs), v)} for c in CONFIGURATIONS}, {"query_labels": objs})
    # seed-means: a 0.50, b 0.55; b's best seed is 2 even though its seed 0 is the best single run of a
    scores = {"a": {0: 0.70, 1: 0.40, 2: 0.40}, "b": {0: 0.50, 1: 0.50, 2: 0.65}}
    sel = tmp_path / "selection.json"
    sel.write_text(json.dumps({"chosen": {"a": 0, "b": 0}}))
    monkeypatch.setattr(R, "METHODS", {"a": [{}], "b": [{}], "c": [{}]})   # c: not selected
    monkeypatch.setattr(R, "selection_path", lambda: sel)
    monkeypatch.setattr(R, "evaluated_seeds", lambda n: sorted(scores[n]))
    monkeypatch.setattr(R, "load", lambda n, job: [run(v) for v in scores[n].values()])
    monkeypatch.setattr(R, "load_seed", lambda n, job, s: [run(scores[n][s])])
    name, seed, by_seed = R.shipped_choice()
    assert (name, seed) == ("b", 2)
    assert by_seed == pytest.approx({0: 0.50, 1: 0.50, 2: 0.65})


@pytest.mark.parametrize("shift,seeds,ships", [(0.0, (0, 1, 2), "v"), (-0.01, (0, 1, 2), "v"), (-0.1, (0, 1, 2), "b"),
                                              (-0.01, (0, 1), "b")])
def test_a_runtime_variant_ships_at_equal_validation_accuracy(monkeypatch, tmp_path, shift, seeds, ships):
    """Amendment 13: the best method's runtime variant ships in its place when the
    paired clustered interval of variant minus method includes 0 or lies above it,
    and only once every seed of the variant is evaluated."""
    import json
    from vatcmr.constants import CONFIGURATIONS
    from vatcmr_train import ow_report as R
    objs = np.repeat(np.arange(20), 3)
    rng = np.random.default_rng(0)
    base = np.repeat(rng.uniform(0.3, 0.7, 20), 3)
    # the variant: the method's per-object scores plus noise of mean 0 over objects, plus the shift
    noise = np.repeat(rng.permutation(np.linspace(-0.05, 0.05, 20)), 3)
    values = {"a": {s: base - 0.2 for s in (0, 1, 2)}, "b": {s: base for s in (0, 1, 2)},
              "v": {s: base + noise + shift for s in seeds}}

    def run(v):
        return ({c: {"ap_k": v} for c in CONFIGURATIONS}, {"query_labels": objs})
    sel = tmp_path / "selection.json"
    sel.write_text(json.dumps({"chosen": {"a": 0, "b": 0, "v": 0}}))
    monkeypatch.setattr(R, "METHODS", {"a": [{}], "b": [{}], "v": [{}]})
    monkeypatch.setattr(R, "RUNTIME_VARIANTS", {"b": "v"})
    monkeypatch.setattr(R, "selection_path", lambda: sel)
    monkeypatch.setattr(R, "evaluated_seeds", lambda n: sorted(values[n]))
    monkeypatch.setattr(R, "load", lambda n, job: [run(v) for v in values[n].values()])
    monkeypatch.setattr(R, "load_seed", lambda n, job, s: [run(values[n][s])])
    assert R.shipped_choice()[0] == ships
    val_mean = {n: float(np.mean(list(v.values()))) for n, v in values.items()}
    shipped, rule = R.shipped_method(val_mean)
    assert shipped == ships
    if len(seeds) < 3:
        assert rule is None
    else:
        assert rule["variant_ships"] == (ships == "v")
        assert (rule["variant_minus_of"]["hi"] >= 0) == (ships == "v")
    assert R.own_parent("v") == "b" and R.own_parent("b") is None
