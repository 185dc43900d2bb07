"""Protocol v2's oracles, attribute targets, balanced batches and seed-and-object
intervals, against direct re-computations."""
import json
import math

import numpy as np
import pytest
import torch

from vatcmr.metrics import per_query_ap
from vatcmr_train import attributes as A
from vatcmr_train import oracle as O
from vatcmr_train import v2


def test_expected_ap_matches_random_orders_of_the_cell():
    rng = np.random.default_rng(0)
    for cell_objects in (1, 2, 3, 6):
        n, r = 5 * cell_objects, 5
        aps = []
        for _ in range(4000):
            rel = np.zeros(n)
            rel[rng.choice(n, r, replace=False)] = 1
            top = rel[:5]
            aps.append(np.sum(top * np.cumsum(top) / np.arange(1, 6)) / 5)
        assert abs(np.mean(aps) - O.expected_ap_at_k(n, r, 5, 5)) < 0.01, cell_objects
    assert O.expected_ap_at_k(5, 5, 5, 5) == 1.0


def test_the_expectation_is_what_the_metric_gives_on_a_cell_of_tied_distances():
    # two objects in one cell (all ten entries at one distance), ranking by a random tie-break
    rng = np.random.default_rng(1)
    gl = np.repeat([0, 1], 5)
    aps = []
    for _ in range(2000):
        g = rng.permutation(10).astype(np.float32)[:, None] * 1e-3   # a random order inside the cell
        ap, _ = per_query_ap(np.zeros((1, 1), np.float32), np.array([0]), g, gl, k=5, full=False)
        aps.append(ap[0])
    assert abs(np.mean(aps) - O.expected_ap_at_k(10, 5, 5, 5)) < 0.01


def _attrs(cells):
    """{id: attributes} with objects in the given (kind, material) cells, ids in order."""
    return {f"s1_{i:04d}": {"kind": k, "material": m, "grade": 0.5, "smooth": m in ("ceramic", "glass")}
            for i, (k, m) in enumerate(cells)}


def test_cell_oracle_on_a_hand_built_catalogue():
    # enrolled: cup/wood x2, bowl/wood, box/steel; unknown (last 2 ids): cup/wood (cell full), pan/iron (empty)
    cells = [("cup", "wood"), ("cup", "wood"), ("bowl", "wood"), ("box", "steel"), ("cup", "wood"), ("pan", "iron")]
    attrs = _attrs(cells)
    counts = {o: 1 for o in attrs}
    o = O.cell_oracle(attrs, counts, {"kind", "material"}, unknown_objects=2)
    two = O.expected_ap_at_k(10, 5, 5, 5)
    assert math.isclose(o["map_at_5"], (2 * two + 1 + 1) / 4)
    assert math.isclose(o["recall_at_1"], (0.5 + 0.5 + 1 + 1) / 4)
    assert math.isclose(o["auroc"], (1 + 0.5) / 2)   # one unknown query rejected for sure, one tied
    # on the material alone (what touch and vision share) the wood cell holds three objects
    m = O.cell_oracle(attrs, counts, {"material"}, unknown_objects=2)
    assert math.isclose(m["recall_at_1"], (1 / 3 * 3 + 1) / 4)


def test_touch_is_asked_no_kind_and_no_grade_of_a_smooth_object():
    manifest = {"objects": [
        {"id": "a", "procedural": {"kind": "cup", "material": "ceramic", "relief": {"kind": "smooth", "angle_rad": math.pi / 2}}},
        {"id": "b", "procedural": {"kind": "box", "material": "steel", "relief": {"kind": "knurl", "angle_rad": math.pi}}}]}
    t = A.Targets(manifest, {"a": 0, "b": 1})
    assert list(t.kind) == [A.KINDS.index("cup"), A.KINDS.index("box")]
    assert np.allclose(t.grade, [0.5, 1.0])
    touch = t.masks("touch", np.array([0, 1]))
    assert not touch["kind"].any() and touch["material"].all() and list(touch["grade"]) == [False, True]
    vision = t.masks("vision", np.array([0, 1]))
    assert all(v.all() for v in vision.values())
    assert A.perceived_categories(("touch",)) & A.perceived_categories(("vision", "audio")) == {"material"}


def test_attribute_heads_loss_is_finite_and_moves_the_heads():
    from vatcmr_train.infonce import AttributeHeads
    manifest = {"objects": [{"id": f"o{i}", "procedural": {"kind": A.KINDS[i % 10], "material": A.MATERIALS[i % 7],
                                                           "relief": {"kind": "ribs", "angle_rad": i / 10}}} for i in range(12)]}
    heads = AttributeHeads(A.Targets(manifest, {f"o{i}": i for i in range(12)}), 0)
    z = {m: torch.nn.functional.normalize(torch.randn(12, 200), dim=1) for m in ("vision", "touch", "audio")}
    loss = heads.loss(z, torch.arange(12))
    loss.backward()
    assert torch.isfinite(loss) and heads.kind.weight.grad.abs().sum() > 0 and heads.grade.weight.grad.abs().sum() > 0


def test_balanced_order_is_a_permutation_of_full_object_blocks():
    labels = np.repeat(np.arange(40), 17)
    order = A.balanced_order(labels, 8, 4, seed=3)
    assert sorted(order) == list(range(len(labels)))
    full = (len(labels) // 32) - 2     # batches before the remainder can run short
    for b in range(full):
        batch = labels[order[b * 32:(b + 1) * 32]]
        _, counts = np.unique(batch, return_counts=True)
        assert len(counts) == 8 and (counts == 4).all(), b


def test_seed_and_object_draws_have_the_mean_as_their_point_and_widen_with_seed_spread():
    objs = np.repeat(np.arange(20), 3)
    base = np.random.default_rng(0).random(60)
    same = np.stack([base, base])
    spread = np.stack([base - 0.2, base + 0.2])
    s_same, s_spread = v2.seeds_and_objects(same, objs), v2.seeds_and_objects(spread, objs)
    assert math.isclose(s_same[0], base.mean()) and math.isclose(s_spread[0], base.mean())
    width = lambda s: np.subtract(*np.quantile(s[1:], [0.975, 0.025]))
    assert width(s_spread) > width(s_same) + 0.1


def test_agreement_vectors_rank_a_gallery_by_embedding_plus_lambda_times_shared_category_agreement():
    # amendment 2: cos(v_q, v_g) x the constant norms = z.z' + lam (c_q c_g BC_kind + BC_material)
    from vatcmr_train.infonce import AttributeHeads
    torch.manual_seed(0)
    heads = AttributeHeads(None, 3)
    z = {m: torch.nn.functional.normalize(torch.randn(6, 200), dim=1) for m in ("vision", "touch", "audio")}
    for lam in (0.5, 2.0):
        v = v2.agreement({m: x.numpy() for m, x in z.items()}, heads, lam)
        with torch.no_grad():
            pk = {m: torch.softmax(heads.kind(x), 1).numpy() for m, x in z.items()}
            pm = {m: torch.softmax(heads.material(x), 1).numpy() for m, x in z.items()}
        c = {"vision": 1.0, "audio": 1.0, "touch": 0.0}
        for q, g in (("vision", "audio"), ("touch", "vision"), ("audio", "touch")):
            bc = lambda p: np.sqrt(p[q])[:, None, :] * np.sqrt(p[g])[None, :, :]
            want = z[q].numpy() @ z[g].numpy().T + lam * (c[q] * c[g] * bc(pk).sum(2) + bc(pm).sum(2))
            norms = math.sqrt((1 + lam * (c[q] + 1)) * (1 + lam * (c[g] + 1)))
            assert np.allclose(v[q] @ v[g].T * norms, want, atol=1e-5), (q, g, lam)
            assert v[q].shape == (6, 217)


def test_the_shipped_row_embeds_as_the_bundle_evaluator_does(tmp_path, monkeypatch):
    # amendment 3: the tensor cache's rows through the bundles' encoders = eval_bundles from the files
    from pathlib import Path
    from fakedata import make_fake_dataset
    from vatcmr.constants import PRESETS
    from vatcmr.data import read_samples
    from vatcmr_train import eval_bundles, tensors as T
    monkeypatch.setattr(T, "CACHE_ROOT", tmp_path / "cache")
    root = tmp_path / "data"
    make_fake_dataset(root, n=(2, 1, 1), n_objects=3)
    t = T.load_tensors(root, PRESETS["robot-patch3"], workers=1)
    got = v2.shipped_embedder()(None, t["test"])
    models = Path(v2.__file__).resolve().parents[1] / "models"
    b = eval_bundles.Bundle(models / "robot_vt")
    test = [s for s in read_samples(root) if s.split == "test"]
    want = b.features(root, test, ("vision", "touch", "audio"))
    for m in want:
        assert got[m].shape == want[m].shape
        assert np.abs(got[m] - want[m]).max() < 1e-5, m


def test_the_grade_observer_puts_the_object_first_where_both_sides_perceive_its_grade():
    # one wood cell of three objects (grades 0.1, 0.2, 0.2), one smooth glass cell of two; the last id unknown
    attrs = {"s1_0000": {"kind": "cup", "material": "wood", "grade": 0.1, "smooth": False},
             "s1_0001": {"kind": "cup", "material": "wood", "grade": 0.2, "smooth": False},
             "s1_0002": {"kind": "cup", "material": "wood", "grade": 0.2, "smooth": False},
             "s1_0003": {"kind": "cup", "material": "glass", "grade": 0.3, "smooth": True},
             "s1_0004": {"kind": "cup", "material": "glass", "grade": 0.4, "smooth": True},
             "s1_0005": {"kind": "pan", "material": "iron", "grade": 0.5, "smooth": False}}
    counts = {o: 1 for o in attrs}
    both = {"kind", "material"}
    va = O.grade_observer(attrs, counts, both, ("vision",), ("audio",), unknown_objects=1)
    two = O.expected_ap_at_k(10, 5, 5, 5)
    assert math.isclose(va["map_at_5"], (1 + two + two + 1 + 1) / 5)          # the two 0.2 objects tie
    assert math.isclose(va["recall_at_1"], (1 + 0.5 + 0.5 + 1 + 1) / 5)
    # touch reads no grade of the smooth glass objects: their cell in random order
    vt = O.grade_observer(attrs, counts, {"material"}, ("vision",), ("touch",), unknown_objects=1)
    assert math.isclose(vt["map_at_5"], (1 + two + two + two + two) / 5)
    # above the category observer of the same categories, which cannot order the wood cell
    cat = O.cell_oracle(attrs, counts, {"material"}, unknown_objects=1)
    assert vt["map_at_5"] > cat["map_at_5"]
    assert O.sees_grade(("vision", "touch"), True) and not O.sees_grade(("touch",), True)


def test_thirty_pass_runs_join_the_rules_at_two_finished_seeds(monkeypatch):
    # amendment 6: the tie and shipping rules (and the test objects) apply to a 30-pass method from its second seed
    done = {("supcon_patch3_e30", 0)}
    monkeypatch.setattr(v2, "finished", lambda m, s: {"done": True} if (m, s) in done else None)
    assert v2.ruled("supcon_patch3") and v2.ruled("shipped")
    assert not v2.ruled("supcon_patch3_e30")
    done.add(("supcon_patch3_e30", 1))
    assert v2.ruled("supcon_patch3_e30") and not v2.ruled("supcon_attr_bal_e30")
    assert v2._against({"value": 0.1}, v2.INCUMBENT_30)["against"] == "supcon_patch3_e30"
    assert "against" not in v2._against({"value": 0.1}, v2.INCUMBENT)


def test_a_copied_ten_pass_state_is_no_finished_thirty_pass_run_and_the_screen_never_joins_the_rules(tmp_path, monkeypatch):
    # amendments 6 and 7: a 30-pass run dir starts as a copy of the finished 10-pass state; until its 30th
    # pass it is not finished, and the 10-pass screen is read on validation objects only
    import torch
    from types import SimpleNamespace
    monkeypatch.setattr(v2, "current", lambda: SimpleNamespace(runs=tmp_path))
    for run, epoch in (("v2_supcon_patch3_wide_seed0", 10), ("v2_supcon_patch3_wide_e30_seed0", 10),
                       ("v2_supcon_patch3_wide_e30_seed1", 30)):
        (tmp_path / run).mkdir()
        torch.save({"done": True, "epoch": epoch}, tmp_path / run / "infonce.pt")
    assert v2.finished("supcon_patch3_wide", 0) is not None
    assert v2.finished("supcon_patch3_wide_e30", 0) is None
    assert v2.finished("supcon_patch3_wide_e30", 1) is not None
    assert not v2.ruled("supcon_patch3_wide_e30")
    torch.save({"done": True, "epoch": 30}, tmp_path / "v2_supcon_patch3_wide_e30_seed0" / "infonce.pt")
    assert v2.ruled("supcon_patch3_wide_e30")
    assert not v2.ruled("supcon_patch3_wide") and not v2.ruled("supcon_patch3_wider")
    assert v2.SCREEN["supcon_patch3_wider"] == "supcon_patch3_wide"
    assert v2.TRAINED_ON["supcon_patch3_wide_e30"] == v2.NEW_SAMPLES_OF["supcon_patch3_wide_e30"] == "train_wide"


def test_the_shipping_rule_exports_the_one_passing_method_at_its_best_validation_seed(monkeypatch):
    # amendment 3: a method replaces onnx/models only where its interval against `shipped` lies above 0
    import pytest
    iv = lambda lo: {"value": lo + 0.02, "lo": lo, "hi": lo + 0.04}
    rep = {"versus_shipped": {"supcon_patch3_e30": iv(-0.01), "supcon_patch3_wide_e30": None}}
    monkeypatch.setattr(v2, "holds", lambda row, models_dir=None: row == v2.SHIPPED)   # amendment 3's bundles there
    with pytest.raises(SystemExit, match="they stay"):
        v2.ship_choice(rep)
    rep["versus_shipped"]["supcon_patch3_wide_e30"] = iv(0.01)
    # per-query values of seeds 0 and 1: seed 1 is the better on validation objects
    runs = {0: None, 1: None}
    monkeypatch.setattr(v2, "load_runs", lambda m, job: runs)
    monkeypatch.setattr(v2, "known_values", lambda r: (np.array([[0.4, 0.5], [0.6, 0.5]]), np.array([3, 4])))
    m, seed, run, cat = v2.ship_choice(rep)
    assert (m, seed, run, cat.name) == ("supcon_patch3_wide_e30", 1, "v2_supcon_patch3_wide_e30_seed1", "graded_train_seed0_wide")
    rep["versus_shipped"]["supcon_patch3_e30"] = iv(0.001)
    with pytest.raises(SystemExit, match="several"):
        v2.ship_choice(rep)
    # amendment 9: once onnx/models holds other bundles, a difference against the old ones ships nothing,
    # and one against the bundles there now does
    monkeypatch.setattr(v2, "holds", lambda row, models_dir=None: row == "shipped_wide_e30")
    with pytest.raises(SystemExit, match="they stay"):
        v2.ship_choice(rep)
    rep["versus_shipped"]["supcon_patch3_wider_e30"] = dict(iv(0.01), against="shipped_wide_e30")
    monkeypatch.setattr(v2, "NOT_SHIPPED", ())
    m, seed, run, cat = v2.ship_choice(rep)
    assert (m, run, cat.name) == ("supcon_patch3_wider_e30", "v2_supcon_patch3_wider_e30_seed1", "graded_train_seed0_wider")
    # session 21's decision: it passed the rule and is not shipped
    monkeypatch.setattr(v2, "NOT_SHIPPED", ("supcon_patch3_wider_e30",))
    with pytest.raises(SystemExit, match="they stay"):
        v2.ship_choice(rep)


def test_the_report_keeps_committed_rows_whose_saved_results_were_lost():
    # amendment 9: a row computed now replaces the committed one; a lost one (None or absent) keeps it
    committed = {"methods": {"a": {"label": "A", "val": {"map_at_5": 0.7}}, "b": {"label": "B", "val": 0.5}},
                 "rust_check": {"val": {"holds": True}, "test": None}, "gone": 1}
    now = {"methods": {"b": {"label": "B2", "val": 0.6}, "a": {"label": "A"}, "c": {"label": "C"}},
           "rust_check": {"val": None, "test": {"holds": False}}}
    got = v2.merged(committed, now)
    assert got["methods"]["a"] == {"label": "A", "val": {"map_at_5": 0.7}}
    assert got["methods"]["b"] == {"label": "B2", "val": 0.6} and got["methods"]["c"] == {"label": "C"}
    assert list(got["methods"]) == ["b", "a", "c"]   # this run's order (the markdown's)
    assert got["rust_check"] == {"val": {"holds": True}, "test": {"holds": False}} and got["gone"] == 1
    # rows of methods keep the methods' order wherever they come from
    got = v2.merged({"supcon_patch3_e30": 1, "supcon_attr_bal": 2}, {"supcon_patch3_wide": 3, "supcon_patch3": None})
    assert list(got) == ["supcon_patch3", "supcon_attr_bal", "supcon_patch3_e30", "supcon_patch3_wide"]


def test_the_shipped_row_stays_the_bundles_amendment_3_scored(tmp_path, capsys):
    # once a v2 run replaces onnx/models, the `shipped` row is not recomputed from the new bundles
    (tmp_path / "robot_vt").mkdir()
    for sha in (v2.SHIPPED_TRAINED_ON, "0" * 64, v2.BUNDLE_ROWS["shipped_wide_e30"]):
        (tmp_path / "robot_vt" / "bundle.json").write_text(json.dumps({"dataset_manifest_sha256": sha}))
        assert v2.amendment_3_bundles(tmp_path) is (sha == v2.SHIPPED_TRAINED_ON)
        assert v2.holds("shipped_wide_e30", tmp_path) is (sha == v2.BUNDLE_ROWS["shipped_wide_e30"])
    # the note goes to stderr: stdout is ship-choice's answer, read by onnx/protocol_v2.sh ship
    assert capsys.readouterr().out == ""
    # amendment 9's reference is the bundles onnx/models holds at this commit
    assert v2.holds("shipped_wide_e30") or not v2.holds(v2.SHIPPED)


def _eval_file(path, means):
    """A `vat-cmr eval --evidence both --out` file whose rankings have these per-configuration MAP@5."""
    path.write_text(json.dumps({r: {c: {"map_at_5": v, "evidence": r} for c in v2.CONFIGURATIONS}
                                for r, v in means.items()}))


def test_amendment_10_gates_pass_only_where_the_candidate_falls_below_the_shipped_bundles_on_none(tmp_path):
    nominal, robot = "graded_val_seed11", "graded_val_seed11_robot"
    _eval_file(tmp_path / f"shipped_{nominal}.json", {"all": 0.929, "cross_modal": 0.722})
    _eval_file(tmp_path / f"shipped_{robot}.json", {"all": 0.55, "cross_modal": 0.24})
    # the cross-modal ranking on nominal objects is the v2 rule's, not a gate: it may fall here
    _eval_file(tmp_path / f"candidate_{nominal}.json", {"all": 0.929, "cross_modal": 0.5})
    _eval_file(tmp_path / f"candidate_{robot}.json", {"all": 0.70, "cross_modal": 0.40})
    g = v2.gates(tmp_path)
    assert g["pass"] and [r["holds"] for r in g["gates"]] == [True, True, True]
    assert abs(g["gates"][0]["shipped"] - 0.929) < 1e-12
    # one configuration lower on the every-sense ranking of nominal objects lowers the mean: it fails
    table = json.loads((tmp_path / f"candidate_{nominal}.json").read_text())
    table["all"][v2.CONFIGURATIONS[3]]["map_at_5"] = 0.9
    (tmp_path / f"candidate_{nominal}.json").write_text(json.dumps(table))
    g = v2.gates(tmp_path)
    assert not g["pass"] and [r["holds"] for r in g["gates"]] == [False, True, True]
    with np.testing.assert_raises(SystemExit):
        v2.main(["gates", "--dir", str(tmp_path)])
    assert json.loads((tmp_path / "gates.json").read_text())["pass"] is False


def test_amendment_15_verdicts_average_each_views_shares_over_the_configurations(tmp_path):
    # one configuration of each view decides differently from the other eleven: the mean moves by 1/12 of it
    for i, (how, cat) in enumerate((h, c) for h in ("nominal", "pooled") for c in v2.VERDICT_VIEWS):
        at = {c: {"open_set": {"at_bundle_threshold": {"threshold": 0.5, "known_accepted": 0.9, "unknown_rejected": 0.6}}}
              for c in v2.CONFIGURATIONS}
        at[v2.CONFIGURATIONS[i]]["open_set"]["at_bundle_threshold"].update(known_accepted=0.3, unknown_rejected=0.0)
        (tmp_path / f"{how}_{cat}.json").write_text(json.dumps({"all": at, "cross_modal": {}}))
    rows = v2.verdicts(tmp_path)
    assert [(r["threshold"], r["catalogue"]) for r in rows] == [(h, c) for h in ("nominal", "pooled") for c in v2.VERDICT_VIEWS]
    for r in rows:
        assert abs(r["known_accepted"] - (11 * 0.9 + 0.3) / 12) < 1e-12 and abs(r["unknown_rejected"] - 0.55) < 1e-12
    v2.main(["verdicts", "--dir", str(tmp_path)])
    table = (tmp_path / "verdicts.md").read_text().splitlines()
    assert table[2] == "| nominal | graded_val_seed11 | all | 0.850 | 0.550 |" and len(table) == 2 + len(rows)
    # a ranking the files do not score is refused, naming it
    with np.testing.assert_raises(SystemExit) as e:
        v2.verdicts(tmp_path, ("all", "cross_modal"))
    assert "no cross_modal verdicts" in str(e.exception)
    # a file without the stored thresholds' verdicts (scored while calibrating) is refused, not averaged
    (tmp_path / "pooled_graded_test_seed12.json").write_text(json.dumps({"all": {c: {"open_set": {}} for c in v2.CONFIGURATIONS}}))
    with np.testing.assert_raises(SystemExit) as e:
        v2.verdicts(tmp_path)
    assert "pooled_graded_test_seed12.json: no all verdicts of stored thresholds" in str(e.exception)


def test_amendment_18_verdicts_read_the_profiles_files_and_both_rankings(tmp_path):
    # amendment 18's stage: the robot views under the nominal thresholds and the robot profile, both rankings
    robot_views = [c for c in v2.VERDICT_VIEWS if c.endswith("_robot")]
    for how, share in (("nominal", 0.4), ("robot_profile", 0.95)):
        for cat in robot_views:
            at = {c: {"open_set": {"at_bundle_threshold": {"threshold": 1.0, "known_accepted": share, "unknown_rejected": 1 - share}}}
                  for c in v2.CONFIGURATIONS}
            (tmp_path / f"{how}_{cat}.json").write_text(json.dumps({"all": at, "cross_modal": at}))
    rows = v2.verdicts(tmp_path, ("all", "cross_modal"))
    assert [(r["threshold"], r["catalogue"], r["ranking"]) for r in rows] == [
        (h, c, k) for h in ("nominal", "robot_profile") for c in robot_views for k in ("all", "cross_modal")]
    assert all(abs(r["known_accepted"] - (0.95 if r["threshold"] == "robot_profile" else 0.4)) < 1e-12 for r in rows)
    # an empty folder has nothing to average: refused
    with np.testing.assert_raises(SystemExit):
        v2.verdicts(tmp_path / "none")


def test_the_half_robot_wider_run_is_a_thirty_pass_run_against_the_bundles_with_only_the_150_objects_row():
    m = "supcon_patch3_wider_aug_e30"
    assert m in v2.STUDY and v2.AGAINST[m] == "shipped_wide_e30"
    assert v2.CATALOGUES[v2.TRAINED_ON[m]] == "graded_train_seed0_wider_robot50"
    assert m in v2.NEW_SAMPLES_OF and v2.NEW_SAMPLES_OF[m] is None


def test_the_half_robot_widest_run_is_a_thirty_pass_run_and_the_robust_candidate_against_the_set_there_now():
    m = "supcon_patch3_widest_aug_e30"
    assert m in v2.STUDY and m not in v2.NOT_SHIPPED
    assert v2.CATALOGUES[v2.TRAINED_ON[m]] == "graded_train_seed0_widest_robot50"
    assert v2.NEW_SAMPLES_OF[m] is None
    # amendment 14: the robust candidate, against the method onnx/models/robust holds (amendment 10's)
    assert (v2.ROBUST, v2.ROBUST_NOW) == (m, "supcon_patch3_wider_aug_e30")


def test_the_widest_run_is_a_nominal_thirty_pass_run_against_the_bundles_not_shipped_and_no_robust_candidate(monkeypatch):
    m = "supcon_patch3_widest_e30"
    # it passed the rule and failed the gates twice (amendments 12 and 13): never the shipping choice again
    assert m in v2.STUDY and v2.AGAINST[m] == "shipped_wide_e30" and m in v2.NOT_SHIPPED
    assert v2.CATALOGUES[v2.TRAINED_ON[m]] == "graded_train_seed0_widest"
    assert v2.NEW_SAMPLES_OF[m] is None and v2.ROBUST != m
    # the rules and the test objects apply once two seeds have finished their 30th pass (amendment 6)
    monkeypatch.setattr(v2, "finished", lambda method, seed: {"done": True} if seed == 0 else None)
    assert not v2.ruled(m)
    monkeypatch.setattr(v2, "finished", lambda method, seed: {"done": True} if seed < 2 else None)
    assert v2.ruled(m)


def test_the_robust_set_takes_the_candidate_only_where_it_did_not_ship_and_beats_the_set_it_holds_on_both_views(tmp_path, monkeypatch):
    import pytest
    cat = tmp_path / v2.CATALOGUES[v2.TRAINED_ON[v2.ROBUST]]
    cat.mkdir()
    (cat / "manifest.json").write_text('{"world": "graded"}')
    models = tmp_path / "models"
    (models / "robot_vt").mkdir(parents=True)
    (models / "robot_vt" / "bundle.json").write_text(json.dumps({"dataset_manifest_sha256": "f" * 64}))
    monkeypatch.setattr(v2, "data", lambda name: tmp_path / v2.CATALOGUES[name])
    monkeypatch.setattr(v2, "load_runs", lambda m, job: {0: None, 1: None})
    monkeypatch.setattr(v2, "known_values", lambda r: (np.array([[0.7, 0.7], [0.6, 0.6]]), np.array([3, 4])))
    mean = lambda v: {"map_at_5": {"value": v}}
    rep = {"methods": {v2.ROBUST: {"val_k5_novel": mean(0.70), "val_robot_k5_novel": mean(0.60)},
                       v2.ROBUST_NOW: {"val_k5_novel": mean(0.470), "val_robot_k5_novel": mean(0.392)}}}
    m, seed, run, c = v2.robust_choice(rep, models)
    assert (m, seed, run, c) == (v2.ROBUST, 0, f"v2_{v2.ROBUST}_seed0", cat)
    rep["methods"][v2.ROBUST]["val_robot_k5_novel"] = mean(0.392)   # equal is not above
    with pytest.raises(SystemExit, match="not above"):
        v2.robust_choice(rep, models)
    rep["methods"][v2.ROBUST]["val_robot_k5_novel"] = mean(0.60)
    # once the candidate is onnx/models (its training catalogue's manifest there), the robust set stays
    from vatcmr.data import manifest_sha256
    (models / "robot_vt" / "bundle.json").write_text(json.dumps({"dataset_manifest_sha256": manifest_sha256(cat)}))
    with pytest.raises(SystemExit, match="is onnx/models now"):
        v2.robust_choice(rep, models)
    del rep["methods"][v2.ROBUST_NOW]
    (models / "robot_vt" / "bundle.json").write_text(json.dumps({"dataset_manifest_sha256": "f" * 64}))
    with pytest.raises(SystemExit, match=f"no val_k5_novel mean of {v2.ROBUST_NOW}"):
        v2.robust_choice(rep, models)


def test_the_graded_tag_is_protocol_v2s_catalogues_and_its_runs_carry_its_name(tmp_path, monkeypatch):
    # amendment 11: v1's benchmark runs the baselines on v2's own catalogues, whatever VAT_CMR_OW_TAG says
    from vatcmr_train import config
    monkeypatch.setattr(config, "_current", None)   # restored after the test
    monkeypatch.setenv("VAT_CMR_RUNS", str(tmp_path))
    monkeypatch.setenv("VAT_CMR_OW_TAG", "gc150")
    assert config.load().ow.catalogues["val"] == "gc150_val_seed1"
    c = config.use_open_world(config.V2_TAG, v2.PRESET)
    assert config.current() is c and c.runs == tmp_path
    assert c.ow.catalogues == {r: v2.CATALOGUES[r] for r in ("train", "val", "val_robot", "test", "test_robot", "test_harsh")}
    assert c.ow.catalogues["test_robot"] == "graded_test_seed12_robot"
    assert c.ow.run_prefix == "graded_patch3_" and c.ow.root == tmp_path / "ow_graded_patch3"


def test_a_sep_run_is_finished_only_with_every_stage_done(tmp_path):
    from vatcmr_train.ow_bench import SEP_STAGES, _ce_module
    stages = list(SEP_STAGES.values())
    for i, stage in enumerate(stages):
        assert not v2.sep_finished(tmp_path)
        torch.save({"done": i < len(stages) - 1, "modules": {}}, tmp_path / f"{stage}.pt")
    assert not v2.sep_finished(tmp_path)   # the last stage saved, not finished
    with pytest.raises(SystemExit, match="stage not finished"):   # and the benchmark refuses to load it
        _ce_module(tmp_path, stages[-1])
    torch.save({"done": True, "modules": {}}, tmp_path / f"{stages[-1]}.pt")
    assert v2.sep_finished(tmp_path) and _ce_module(tmp_path, stages[-1]) == {}


def test_a_bench_baseline_is_scored_on_v2s_views_once_and_not_built_again(tmp_path, monkeypatch):
    from test_open_world import FakeTensors, Identity
    rng = np.random.default_rng(0)
    train, cats = FakeTensors(6, 1, 10), {"val": FakeTensors(20, 5, 4), "val_robot": FakeTensors(20, 5, 4)}
    centres = rng.normal(size=(20, 8))

    def inputs(role, split):   # each object's samples near its own centre: a baseline that ranks perfectly
        t = (train if role == "train" else cats[role])[split]
        return {m: (centres[t.labels] + 0.05 * rng.normal(size=(t.n, 8))).astype(np.float32) for m in v2.MODALITIES}
    built = []
    monkeypatch.setattr(v2, "results_dir", lambda: tmp_path)
    monkeypatch.setattr(v2, "bench_method", lambda m, s: built.append((m, s)) or (Identity, inputs))
    v2.evaluate_bench("vatcmr", 1, train, cats, True)
    assert built == [("vatcmr", 1)]
    s = v2.method_summary("vatcmr", "val_robot_k5_novel")
    assert s["seeds"] == [1] and s["map_at_5"]["value"] == pytest.approx(1.0) and s["auroc"]["value"] > 0.9
    assert v2.method_summary("vatcmr", "train_new_samples")["map_at_5"]["value"] == pytest.approx(1.0)
    v2.evaluate_bench("vatcmr", 1, train, cats, True)
    assert built == [("vatcmr", 1)]   # everything saved: the method is not built again
    monkeypatch.setattr(v2, "bench_method", lambda m, s: None)   # a seed whose encoders are not finished
    v2.evaluate_bench("vatcmr", 0, train, cats, True)
    assert not (tmp_path / "vatcmr" / "seed0").exists()


def test_the_baseline_target_is_met_only_where_every_test_interval_lies_above_zero():
    iv = lambda lo: {"value": lo + 0.02, "lo": lo, "hi": lo + 0.04, "seeds": [0, 1]}
    rep = {"incumbent_vs_baselines": {b: {"val_k5_novel": iv(0.01), "test_k5_novel": iv(0.01)} for b in v2.BASELINES}}
    text = lambda: "\n".join(v2.baseline_lines(rep))
    assert "excludes 0: **met**" in text() and text().count("| yes |") == len(v2.BASELINES)
    rep["incumbent_vs_baselines"]["vatcmr"]["test_k5_novel"] = iv(-0.01)
    assert "**not met**: no interval above 0 against vatcmr (vatcmr +0.010 [-0.010, +0.030])" in text()
    rep["incumbent_vs_baselines"]["objectfolder"]["test_k5_novel"] = None   # not scored on test yet: no verdict
    assert "Issue 29's target" not in text() and "| objectfolder | 0, 1 | +0.030 [+0.010, +0.050] | - | - |" in text()
    rep = {"incumbent_vs_baselines": {b: {"val_k5_novel": None, "test_k5_novel": None} for b in v2.BASELINES}}
    assert "have not run under protocol v2 yet" in text()
    assert not set(v2.BASELINES) & (set(v2.AGAINST) | set(v2.TRAINED_ON)) and set(v2.BASELINES) <= set(v2.METHODS)


def test_amendment_17_reads_infonce_at_the_shipped_budget_and_the_others_at_the_frozen_one():
    iv = lambda lo: {"value": lo + 0.02, "lo": lo, "hi": lo + 0.04, "seeds": [0, 1]}
    # the shipped bundles minus the baseline: the baseline minus the bundles, mirrored
    d = v2.negated(dict(iv(-0.05), against="shipped_wide_e30", excludes_zero=True))
    assert (d["value"], d["lo"], d["hi"], d["against"]) == (pytest.approx(0.03), pytest.approx(0.01), pytest.approx(0.05), "shipped_wide_e30")
    assert v2.negated(None) is None
    rep = {"incumbent_vs_baselines": {b: {"val_k5_novel": iv(0.01), "test_k5_novel": iv(0.01)} for b in v2.BASELINES},
           "shipped_vs_baselines": {"infonce_patch3_wide_e30": {"val_k5_novel": iv(0.01), "test_k5_novel": iv(-0.01)}}}
    text = lambda: "\n".join(v2.shipped_budget_lines(rep))
    # InfoNCE's frozen-budget win is not what the target reads once it has run at the shipped budget
    assert "**not met**: infonce_patch3_wide_e30 +0.010 [-0.010, +0.030] (the shipped budget)." in text()
    assert "| infonce_patch3_wide_e30 | 0, 1 | +0.030 [+0.010, +0.050] | +0.010 [-0.010, +0.030] | no |" in text()
    rep["shipped_vs_baselines"]["infonce_patch3_wide_e30"]["test_k5_novel"] = iv(0.02)
    assert "excludes 0, each baseline at the largest budget it was run at: **met**." in text()
    # the other baselines at the frozen budget: a loss there is named with its budget
    rep["incumbent_vs_baselines"]["vatcmr"]["test_k5_novel"] = iv(-0.02)
    assert "**not met**: vatcmr +0.000 [-0.020, +0.020] (v2's frozen budget)." in text()
    rep["shipped_vs_baselines"] = {}
    assert v2.shipped_budget_lines(rep) == []
    assert set(v2.SHIPPED_BUDGET_BASELINES.values()) <= set(v2.BASELINES)
    assert set(v2.SHIPPED_BUDGET_BASELINES) <= set(v2.AGAINST) and not set(v2.SHIPPED_BUDGET_BASELINES) & set(v2.BASELINES)


def test_the_shipped_rows_read_the_bundles_vat_cmr_v2_models_names(tmp_path, monkeypatch):
    # a dry run of `onnx/protocol_v2.sh ship` on a copy reads (and replaces) the copy, never onnx/models
    from vatcmr_train import config
    monkeypatch.setattr(config, "_current", None)
    monkeypatch.delenv("VAT_CMR_V2_MODELS", raising=False)
    assert config.load().v2_models == config.V2_MODELS and config.V2_MODELS.name == "models"
    (tmp_path / "robot_vt").mkdir()
    (tmp_path / "robot_vt" / "bundle.json").write_text(json.dumps({"dataset_manifest_sha256": "ab" * 32}))
    monkeypatch.setenv("VAT_CMR_V2_MODELS", str(tmp_path))
    config.load()
    assert v2.models() == tmp_path and v2.trained_on() == "ab" * 32 and not v2.holds(v2.SHIPPED)


def test_the_fifteen_pass_run_is_finished_at_its_fifteenth_pass_and_keeps_the_one_budget(tmp_path, monkeypatch):
    # amendment 19: 2,550 objects x 20 samples, 15 passes: the samples seen of 30 passes over 25,500
    import torch
    from types import SimpleNamespace
    m = "supcon_patch3_widest20_bal_e15"
    assert m in v2.STUDY and v2.AGAINST[m] == "shipped_wide_e30" and m not in v2.NOT_SHIPPED and v2.ROBUST != m
    assert v2.CATALOGUES[v2.TRAINED_ON[m]] == "graded_train_seed0_widest20" and v2.NEW_SAMPLES_OF[m] is None
    assert v2.REGISTRY[m].passes * 51000 == v2.PASSES_30 * 25500
    monkeypatch.setattr(v2, "current", lambda: SimpleNamespace(runs=tmp_path))
    for seed, epoch in ((0, 14), (1, 15)):
        (tmp_path / f"v2_{m}_seed{seed}").mkdir()
        torch.save({"done": True, "epoch": epoch, "history": [{"val_objects_map5": 0.5}] * epoch},
                   tmp_path / f"v2_{m}_seed{seed}" / "infonce.pt")
    assert v2.finished(m, 0) is None and v2.finished(m, 1) is not None
    assert not v2.ruled(m)
    torch.save({"done": True, "epoch": 15, "history": [{"val_objects_map5": 0.5}] * 15},
               tmp_path / f"v2_{m}_seed0" / "infonce.pt")
    assert v2.ruled(m) and len(v2.curve(m)) == 15


def test_a_training_catalogue_is_loaded_only_when_a_result_needs_it():
    # evaluate's image statistics of a method's own catalogue: a method whose results are all saved never loads it
    calls = []
    lazy = v2._Lazy(lambda: calls.append(1) or {"train": "tensors"})
    assert calls == []
    assert lazy["train"] == "tensors" and lazy["train"] == "tensors" and lazy.get("x") is None
    assert calls == [1]


def test_amendment_20_reads_infonce_at_amendment_19s_budget_against_that_method_and_the_others_at_the_frozen_one():
    b = "infonce_patch3_widest20_e15"
    m, stands_for = v2.METHOD_BUDGET_BASELINES[b]
    # the same catalogue and samples seen as the method it is paired with; never a candidate
    assert v2.TRAINED_ON[b] == v2.TRAINED_ON[m] and v2.REGISTRY[b].passes == v2.REGISTRY[m].passes
    assert b in v2.ALL_BASELINES and b not in v2.AGAINST and stands_for in v2.BASELINES and m in v2.REGISTRY
    iv = lambda lo: {"value": lo + 0.02, "lo": lo, "hi": lo + 0.04, "seeds": [0, 1]}
    rep = {"incumbent_vs_baselines": {o: {"val_k5_novel": iv(0.01), "test_k5_novel": iv(0.01)} for o in v2.BASELINES},
           "method_vs_baselines": {b: {"val_k5_novel": iv(0.01), "test_k5_novel": iv(-0.01)}}}
    text = lambda: "\n".join(v2.method_budget_lines(rep))
    assert f"**not met**: {b} +0.010 [-0.010, +0.030] ({m}'s budget)." in text()
    # the frozen-budget InfoNCE row it stands for is not read again; a loss elsewhere is named with its budget
    rep["incumbent_vs_baselines"][stands_for]["test_k5_novel"] = iv(-0.05)
    rep["method_vs_baselines"][b]["test_k5_novel"] = iv(0.02)
    assert "**met**." in text()
    rep["incumbent_vs_baselines"]["vatcmr"]["test_k5_novel"] = iv(-0.02)
    assert "**not met**: vatcmr +0.000 [-0.020, +0.020] (v2's frozen budget)." in text()
    rep["method_vs_baselines"][b]["test_k5_novel"] = None   # not on the test objects yet: no verdict
    assert "Issue 29's target" not in text() and f"| {b} | 0, 1 |" in text()
    rep["method_vs_baselines"] = {b: {"val_k5_novel": None, "test_k5_novel": None}}
    assert v2.method_budget_lines(rep) == []


def test_amendment_21_continues_both_fifteen_pass_runs_to_thirty_and_reads_each_against_its_own():
    cand, base = "supcon_patch3_widest20_bal_e30", "infonce_patch3_widest20_e30"
    for m, before in ((cand, "supcon_patch3_widest20_bal_e15"), (base, "infonce_patch3_widest20_e15")):
        r = v2.REGISTRY[m]
        # the same catalogue as the run it continues, twice its passes, finished only at the 30th
        assert r.continues == before and r.trained_on == v2.REGISTRY[before].trained_on
        assert r.passes == 2 * v2.REGISTRY[before].passes == 30 and m in v2.STUDY
    # the candidate's rule reads the bundle row of what onnx/models held when amendment 21 was written
    assert v2.AGAINST[cand] == "shipped_widest20" and "shipped_widest20" in v2.BUNDLE_ROWS
    assert cand in v2.NOT_SHIPPED   # it fell on amendment 10's nominal every-sense gate: ship does not pick it again
    assert v2.METHOD_BUDGET_BASELINES[base] == (cand, "infonce_patch3") and base not in v2.AGAINST
    assert v2.BUDGET_AMENDMENT[base] == 21
    iv = {"value": 0.03, "lo": 0.01, "hi": 0.05, "seeds": [0, 1]}
    lines = v2.curve_lines({cand: [0.5, 0.7, 0.6]}, {}, {cand: iv, base: None})
    assert f"| {cand} | 0.500 | 0.700 | 0.600 | pass 2: 0.700 |" in lines
    assert f"| {cand} | supcon_patch3_widest20_bal_e15 | +0.030 [+0.010, +0.050] |" in lines
    assert not any(base in l for l in lines)   # no difference yet: no row
    assert not any("15-pass run it continues" in l for l in v2.curve_lines({cand: [0.5]}, {}, {cand: None}))
