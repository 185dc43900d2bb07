"""Protocol v2's stages (onnx/PROTOCOL.md, "Protocol v2"): the per-query results of
each trained method and seed, and the report onnx/results/protocol_v2.{md,json}
with the oracles beside every method.

    python -m vatcmr_train v2 evaluate --split val     # every finished run, saved per query
    python -m vatcmr_train v2 report                   # the tables, from the saved results only
    python -m vatcmr_train v2 ship-choice              # amendment 3's shipping rule: the run that replaces onnx/models

Runs are `v2_<method>_seed<s>` under the runs root (onnx/protocol_v2.sh trains
them); results go to <runs>/v2/<method>/seed<s>/<job>.npz. Intervals resample
query objects (clustered) and training seeds together, 2,000 draws, paired
between methods by sharing the draws.

Beside the trained methods (amendments to v2): `supcon_attr_bal_agree` re-ranks
`supcon_attr_bal`'s runs by attribute agreement, its lambda chosen once on
validation objects (amendment 2); `shipped` scores onnx/models through
onnxruntime (amendment 3); `supcon_patch3_aug` trains on the half-robot
catalogue (amendment 5); the `_e30` runs are 30 passes (amendments 4, 6);
`supcon_patch3_wide` trains on 510 objects x 50 samples (amendment 7).
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
from pathlib import Path

import numpy as np
import torch

from vatcmr.constants import CONFIGURATIONS, MODALITIES, PRESETS

from .common import set_threads
from . import demo_gate
from .config import V2_CATALOGUES, V2_TAG, current
from .open_world import NovelView, ReferenceView, load_results, novel_results, reference_results, save_results
from .oracle import oracles
from .protocol import LEVEL, N_RESAMPLES

# amendment 6: the one budget, as passes over 25,500 samples
PASSES_30 = 30


@dataclasses.dataclass(frozen=True)
class Method:
    """One v2 method, registered once: what the report calls it, and how each stage treats it."""
    label: str
    # amendment 5: its training catalogue (a V2_CATALOGUES role; its image statistics are that catalogue's)
    trained_on: str = "train"
    # amendment 9: the bundle row its tie and shipping rule pair against (None: a method, see build_report)
    against: str | None = None
    # amendment 7: the catalogue whose test split holds new samples of its own training objects;
    # None (amendment 10): a catalogue without test samples, so only the 150 shared objects' row
    new_samples: str | None = "train"
    # amendments 4, 6: a study run, finished only at this pass (30: a copied 10-pass state is not finished;
    # amendment 19: 15 passes of 51,000 samples, the one budget); 0: finished when its run says so
    passes: int = 0
    # amendment 21: the finished method whose last state this run continues (read against it, paired)
    continues: str | None = None


def _more_objects(label, catalogue, passes=30, new_samples="own", against="shipped_wide_e30", continues=None) -> Method:
    """A run of supcon_patch3's schedule on a larger training catalogue (amendments 7-21)."""
    return Method(label, catalogue, against, catalogue if new_samples == "own" else new_samples, passes, continues)


# amendments 7 and 8's runs (against=None) came before amendment 9's bundle rows: paired against their own references
REGISTRY = {
    "supcon_patch3": Method("Supervised contrastive, patch3 encoders, one space (the incumbent)"),
    "supcon_attr": Method("supcon_patch3 + attribute heads (kind, material, grade; each sense what it perceives)"),
    "supcon_attr_bal": Method("supcon_attr with class-balanced batches (32 objects x 4 samples)"),
    "supcon_attr_bal_agree": Method("supcon_attr_bal's encoders ranked with attribute agreement (amendment 2)"),
    "supcon_patch3_e30": Method("supcon_patch3 at 30 passes (amendments 4, 6)", passes=PASSES_30),
    "supcon_attr_bal_e30": Method("supcon_attr_bal at 30 passes (amendments 4, 6)", passes=PASSES_30),
    "supcon_patch3_aug": Method("supcon_patch3 trained on half-robot samples (amendment 5)", "train_robot50"),
    "supcon_patch3_wide": _more_objects("supcon_patch3 on 510 training objects x 50 samples (amendment 7), 10 passes: a screen",
                                        "train_wide", passes=0, against=None),
    "supcon_patch3_wide_e30": _more_objects("supcon_patch3_wide at 30 passes (amendment 7)", "train_wide", against=None),
    "supcon_patch3_wider": _more_objects("supcon_patch3 on 1,020 training objects x 25 samples (amendment 8), 10 passes: a screen",
                                         "train_wider", passes=0, against=None),
    "supcon_patch3_wider_e30": _more_objects("supcon_patch3_wider at 30 passes (amendment 9)", "train_wider"),
    "supcon_patch3_wider_aug_e30": _more_objects("supcon_patch3 on half-robot samples of the 1,020 objects, 30 passes (amendment 10)",
                                                 "train_wider_robot50", new_samples=None),
    "supcon_patch3_widest_e30": _more_objects("supcon_patch3 on 2,550 training objects x 10 samples, 30 passes (amendment 12)",
                                              "train_widest", new_samples=None),
    "supcon_patch3_widest_aug_e30": _more_objects("supcon_patch3 on half-robot samples of the 2,550 objects, 30 passes (amendment 14)",
                                                  "train_widest_robot50", new_samples=None),
    "supcon_patch3_widest_bal_e30": _more_objects("supcon_patch3 on the 2,550 objects in batches of 64 objects x 2 samples, "
                                                  "30 passes (amendment 16)", "train_widest", new_samples=None),
    "supcon_patch3_widest20_bal_e15": _more_objects("supcon_patch3 on 2,550 objects x 20 samples in batches of 64 objects x "
                                                    "2 samples, 15 passes: the one budget (amendment 19)", "train_widest20",
                                                    passes=15, new_samples=None),
    "supcon_patch3_widest20_bal_e30": _more_objects("supcon_patch3_widest20_bal_e15 continued to 30 passes: twice the one "
                                                    "budget (amendment 21)", "train_widest20", new_samples=None,
                                                    against="shipped_widest20", continues="supcon_patch3_widest20_bal_e15"),
    "shipped": Method("the bundles shipped until session 20 (v1's supcon_patch3 seed 2, catalogue gc150; amendment 3)"),
    "shipped_wide_e30": Method("the bundles shipped in session 20 (supcon_patch3_wide_e30 seed 0; amendment 9's reference)"),
    "infonce_patch3": Method("Baseline: InfoNCE, label-free, patch3 encoders, one space (amendment 11)"),
    "infonce_patch3_wide_e30": _more_objects("Baseline: InfoNCE, label-free, on the 510 objects x 50 samples, 30 passes: "
                                             "the shipped bundles' budget (amendment 17)", "train_wide"),
    "infonce_patch3_widest20_e15": _more_objects("Baseline: InfoNCE, label-free, on the 2,550 objects x 20 samples, 15 "
                                                 "passes: amendment 19's budget (amendment 20)", "train_widest20",
                                                 passes=15, new_samples=None, against=None),
    "infonce_patch3_widest20_e30": _more_objects("Baseline: infonce_patch3_widest20_e15 continued to 30 passes: "
                                                 "amendment 21's budget", "train_widest20", new_samples=None, against=None,
                                                 continues="infonce_patch3_widest20_e15"),
    "shipped_widest20": Method("the bundles shipped in session 28 (supcon_patch3_widest20_bal_e15 seed 1; amendment 21's reference)"),
    "vatcmr": Method("Baseline: the paper-literal VAT-CMR (per-sense CE encoders, single-token attention triplet heads; amendment 11)"),
    "objectfolder": Method("Baseline: the ObjectFolder-style model (DSCMR on the per-sense CE encoders; amendment 11)"),
}
# what the stages read, derived from REGISTRY (each keeps only the methods that differ from the default)
METHODS = {n: m.label for n, m in REGISTRY.items()}
AGAINST = {n: m.against for n, m in REGISTRY.items() if m.against}
TRAINED_ON = {n: m.trained_on for n, m in REGISTRY.items() if m.trained_on != "train"}
NEW_SAMPLES_OF = {n: m.new_samples for n, m in REGISTRY.items() if m.new_samples != "train"}
STUDY = tuple(n for n, m in REGISTRY.items() if m.passes)
# amendment 11 to v2: the baselines at v2's frozen budget, each paired against the incumbent (no rule, never shipped)
BASELINES = ("infonce_patch3", "vatcmr", "objectfolder")
# amendment 17: baselines at the shipped bundles' budget, each paired against its AGAINST row (no rule, never
# shipped), and the frozen-budget baseline each stands for in issue 29's target
SHIPPED_BUDGET_BASELINES = {"infonce_patch3_wide_e30": "infonce_patch3"}
# amendment 20: baselines at a shipped method's budget, each paired against that method (both seeds of each
# side), and the frozen-budget baseline each stands for in issue 29's target
METHOD_BUDGET_BASELINES = {"infonce_patch3_widest20_e15": ("supcon_patch3_widest20_bal_e15", "infonce_patch3"),
                           "infonce_patch3_widest20_e30": ("supcon_patch3_widest20_bal_e30", "infonce_patch3")}
# the amendment that ran each of them
BUDGET_AMENDMENT = {"infonce_patch3_widest20_e15": 20, "infonce_patch3_widest20_e30": 21}
ALL_BASELINES = BASELINES + tuple(SHIPPED_BUDGET_BASELINES) + tuple(METHOD_BUDGET_BASELINES)
# those that v1's open-world benchmark trains on v2's catalogues (tag "graded", preset robot-patch3): its method names
BENCH = {"vatcmr": "vatcmr_single", "objectfolder": "objectfolder_own"}
# amendment 3 to v2: onnx/models' encoders as a row (scored, never trained here)
SHIPPED = "shipped"
# the row is of the bundles onnx/models held when amendment 3 was written: their training catalogue's manifest
SHIPPED_TRAINED_ON = "b827b28912b0e2d1185778d895f471141edc4c13c66bf2091406da29fdd6fe93"
# amendment 9: rows of bundles onnx/models held, each by its training catalogue's manifest (scored while it holds them)
BUNDLE_ROWS = {SHIPPED: SHIPPED_TRAINED_ON,
               "shipped_wide_e30": "fca049fe25bfff39e2216a635411d3c54235ce3d6a9db213500338cba8a6a46d",
               "shipped_widest20": "0933f988778c41dff4fbf1ad115f87ceeade882a360698e687629a25900920e4"}
# methods that passed the rule and are not shipped: amendment 9's (the decision after its status: the node's
# every-sense ranking and the demo fell with it), amendment 12's (amendment 10's gates, read again under
# amendment 13's calibration), amendment 16's and amendment 21's (the same gates)
NOT_SHIPPED = ("supcon_patch3_wider_e30", "supcon_patch3_widest_e30", "supcon_patch3_widest_bal_e30",
               "supcon_patch3_widest20_bal_e30")
# amendments 7, 8: 10-pass screens, each paired against its own reference on validation objects only (no rule, no test)
SCREEN = {"supcon_patch3_wide": "supcon_patch3", "supcon_patch3_wider": "supcon_patch3_wide"}
# amendment 6: at 30 passes the rules apply (against this incumbent) once a method has two seeds there
INCUMBENT_30 = "supcon_patch3_e30"
# amendment 2 to v2: a method that re-ranks another's runs, no training of its own
RUN_OF = {"supcon_attr_bal_agree": "supcon_attr_bal"}
AGREE = "supcon_attr_bal_agree"
LAMBDAS = (0.25, 0.5, 1.0, 2.0, 4.0)
INCUMBENT = "supcon_patch3"
PRESET = "robot-patch3"
SEEDS = (0, 1, 2)
CATALOGUES = V2_CATALOGUES
RESULTS = Path(__file__).resolve().parents[1] / "results"
K = 5


def data(name) -> Path:
    return current().ow.data / CATALOGUES[name]


def results_dir() -> Path:
    return current().runs / "v2"


def finished(method, seed):
    ckpt = current().runs / f"v2_{RUN_OF.get(method, method)}_seed{seed}" / "infonce.pt"
    if not ckpt.is_file():
        return None
    st = torch.load(ckpt, map_location="cpu", weights_only=False)
    if st.get("epoch", 0) < REGISTRY[method].passes:
        return None
    return st if st.get("done") else None


def evaluate(split: str):
    """Every finished (method, seed): its novel-object results on `split` (val: also new samples of
    the training objects), skipping what is saved. On validation objects, amendment 2's lambda grid
    first, and its choice once (choice.json) before any result of the chosen lambda."""
    from .tensors import load_tensors
    preset = PRESETS[PRESET]
    train = load_tensors(data("train"), preset)
    jobs = ["val", "val_robot"] if split == "val" else ["test", "test_robot", "test_harsh"]
    cats = {j: load_tensors(data(j), preset) for j in jobs if (data(j) / "manifest.json").is_file()}
    if split == "val":
        agree_grid(train, cats["val"])
    for m in METHODS:
        if split != "val" and not ruled(m):
            continue
        for s in SEEDS:
            if m in BENCH:
                evaluate_bench(m, s, train, cats, split == "val")
                continue
            embed = _embedder(m, s, preset)
            if embed is None:
                continue
            norm = _Lazy(lambda m=m: load_tensors(data(TRAINED_ON[m]), preset)) if m in TRAINED_ON else train
            save_novel(m, s, cats, _Joint, lambda j, t: {sp: embed(norm, t[sp]) for sp in ("train", "test")})
            out = result_path(m, s, "train_new_samples")
            # amendment 3: not the bundles' training objects; amendment 10: no test samples of its own objects
            if split == "val" and m not in BUNDLE_ROWS and NEW_SAMPLES_OF.get(m, "train") and not out.is_file():
                own = load_tensors(data(NEW_SAMPLES_OF[m]), preset) if m in NEW_SAMPLES_OF else train
                view = ReferenceView(own, K)
                if len(view.query_rows):   # amendment 8's catalogue: K test samples per object, no query left
                    save_results(out, reference_results(_Joint, embed(norm, own["test"]), view), view)
            out = result_path(m, s, "train150_new_samples")
            if split == "val" and m in NEW_SAMPLES_OF and not out.is_file():   # the addendum: the 150 shared objects
                view = ReferenceView(train, K)
                save_results(out, reference_results(_Joint, embed(norm, train["test"]), view), view)


class _Lazy:
    """A catalogue's tensors, loaded on first use: a method whose results are all saved needs no training
    catalogue (amendment 19 deleted some to make room)."""
    def __init__(self, load):
        self._load, self._tensors = load, None

    def _get(self):
        if self._tensors is None:
            self._tensors = self._load()
        return self._tensors

    def __getattr__(self, name):
        return getattr(self._get(), name)

    def __getitem__(self, key):
        return self._get()[key]


def result_path(method, seed, job) -> Path:
    """Where a method's per-query results of one job (`<role>_k5_novel`, `train_new_samples`, ...) at a seed are saved."""
    return results_dir() / method / f"seed{seed}" / f"{job}.npz"


def save_novel(m, s, cats, method, feats_of):
    """Method `m`'s novel-object results at seed `s` on each catalogue of `cats` ({role: tensors}) not saved yet,
    ranked by `method` on feats_of(role, tensors) ({"train": ..., "test": ...} features of that catalogue)."""
    for j, t in cats.items():
        out = result_path(m, s, f"{j}_k5_novel")
        if not out.is_file():
            view = NovelView(t, K)
            save_results(out, novel_results(method, feats_of(j, t), view), view)
            print(f"{m} seed {s}: {out.name}")


@functools.cache
def _bench_features():
    """One `ow_bench.Features` per process, so that the baselines' seeds share its loaded tensors."""
    from . import ow_bench
    return ow_bench.Features()


def bench_method(method, seed):
    """Amendment 11: (method, inputs(role, split)) of a baseline that v1's benchmark trains on v2's catalogues,
    once its `sep` encoders of `seed` are finished and its setting is chosen on seed 0's validation objects
    (`ow_bench select`); None until then. Heads the `ow_bench heads` stage has not trained yet are trained here,
    by the same code. From here on the process's benchmark is v2's (`config.use_open_world`): v2 reads only the
    data root of it."""
    from . import config, ow_bench
    from .common import Logger
    config.use_open_world(V2_TAG, PRESET)
    sel, name = config.selection_path(), BENCH[method]
    chosen = json.loads(sel.read_text())["chosen"].get(name) if sel.is_file() else None
    if chosen is None or not sep_finished(ow_bench.encoder_run("sep", seed)):
        return None
    return ow_bench.build(_bench_features(), name, config.METHODS[name][chosen], seed,
                          Logger(config.root() / "bench.log"))


def sep_finished(run: Path) -> bool:
    """Whether a `sep` encoder run has every stage (`ow_bench.SEP_STAGES`) finished."""
    from .ow_bench import SEP_STAGES, finished_stage
    return all(finished_stage(run, st) is not None for st in SEP_STAGES.values())


def evaluate_bench(m, s, train, cats, with_train: bool):
    """A BENCH baseline's results at seed `s` on the catalogues `cats` ({role: tensors}), and with `with_train`
    on new samples of the training objects, skipping what is saved."""
    own = result_path(m, s, "train_new_samples")
    if all(result_path(m, s, f"{j}_k5_novel").is_file() for j in cats) and (own.is_file() or not with_train):
        return
    got = bench_method(m, s)
    if got is None:
        return
    method, inputs = got
    save_novel(m, s, cats, method, lambda j, t: {sp: inputs(j, sp) for sp in ("train", "test")})
    if with_train and not own.is_file():
        view = ReferenceView(train, K)
        save_results(own, reference_results(method, inputs("train", "test"), view), view)


def ruled(method) -> bool:
    """Whether the tie and shipping rules (and so the test objects) apply to a method: every method but
    amendment 7's screen and the 30-pass runs, which join at two finished seeds (amendment 6)."""
    if method in SCREEN:
        return False
    return method not in STUDY or sum(finished(method, s) is not None for s in SEEDS) >= 2


def _model(method, seed, preset):
    """(model, heads or None) of a finished run, or None."""
    from .infonce import AttributeHeads, InfoNCEModel
    st = finished(method, seed)
    if st is None:
        return None
    model = InfoNCEModel(preset, seed)
    model.load_state_dict(st["modules"]["model"])
    model.eval()
    heads = None
    if "heads" in st["modules"]:
        heads = AttributeHeads(None, seed)   # the trained heads; no targets (they only train)
        heads.load_state_dict(st["modules"]["heads"])
        heads.eval()
    return model, heads


def agreement(feats, heads, lam):
    """{sense: [N, 217]} amendment 2's vectors from {sense: [N, 200]} embeddings."""
    from .infonce import AgreementEncoder
    with torch.no_grad():
        return {m: AgreementEncoder(None, heads, m, lam).of_embedding(torch.from_numpy(z)).numpy()
                for m, z in feats.items()}


def models() -> Path:
    """The bundles the shipped rows score and `ship` replaces: onnx/models, or VAT_CMR_V2_MODELS (config)."""
    return current().v2_models


def shipped_embedder(models_dir=None):
    """Amendment 3: embed(_, split) -> {sense: [N, 200]} of the bundles' encoders (the three share them)
    through onnxruntime, the images normalised with the bundle's own statistics."""
    import onnxruntime as ort
    models_dir = models_dir or models()
    dirs = sorted(p for p in Path(models_dir).iterdir() if (p / "bundle.json").is_file())
    bundles = [json.loads((d / "bundle.json").read_text()) for d in dirs]
    encs = {m: {(b["files_sha256"][b["encoders"][m]["file"]], json.dumps(b["encoders"][m], sort_keys=True))
                for b in bundles} for m in MODALITIES}
    if any(len(v) != 1 for v in encs.values()):
        raise ValueError(f"the bundles of {models_dir} do not share their encoders: not one space")
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    spec = bundles[0]["encoders"]
    sess = {m: ort.InferenceSession(str(dirs[0] / spec[m]["file"]), so, providers=["CPUExecutionProvider"])
            for m in MODALITIES}

    def inputs(split_t, m, i):
        if m == "audio":
            return np.asarray(split_t.audio[i], np.float32).reshape(spec[m]["input_shape"])
        x = (getattr(split_t, m)[i].astype(np.float32) / 255.0 - np.asarray(spec[m]["mean"], np.float32)) \
            / np.asarray(spec[m]["std"], np.float32)
        return np.ascontiguousarray(x.transpose(2, 0, 1)[None], np.float32)

    def embed(_norm, split_t):
        return {m: np.concatenate([sess[m].run(None, {"input": inputs(split_t, m, i)})[0] for i in range(split_t.n)])
                for m in MODALITIES}
    return embed


def holds(row, models_dir=None) -> bool:
    """Whether onnx/models holds the bundles of a row of BUNDLE_ROWS (amendments 3, 9); once a v2 run
    replaced them, the row stays theirs, from its saved results (git history restores the bundles)."""
    if trained_on(models_dir) == BUNDLE_ROWS[row]:
        return True
    print(f"{models_dir or models()} does not hold the bundles of the `{row}` row: it is theirs, from saved results",
          file=sys.stderr)   # stdout is ship-choice's answer to onnx/protocol_v2.sh ship
    return False


def trained_on(models_dir=None):
    """The training catalogue's manifest sha256 that the bundles of `models_dir` (default: models()) record."""
    return json.loads((Path(models_dir or models()) / "robot_vt" / "bundle.json").read_text()).get("dataset_manifest_sha256")


def amendment_3_bundles(models_dir=None) -> bool:
    """Whether onnx/models still holds the bundles amendment 3 scores."""
    return holds(SHIPPED, models_dir)


def _embedder(method, seed, preset):
    """embed(norm_tensors, split) -> {sense: vectors} of a finished (method, seed), or None; the
    agreement method needs its lambda chosen first; `shipped` has seed 0 only."""
    from .infonce import embeddings
    if method in BUNDLE_ROWS:
        return shipped_embedder() if seed == 0 and holds(method) else None
    got = _model(method, seed, preset)
    if got is None:
        return None
    model, heads = got
    if method != AGREE:
        return lambda norm, split_t: embeddings(model, norm, split_t)
    choice = load_choice()
    if choice is None:
        return None
    return lambda norm, split_t: agreement(embeddings(model, norm, split_t), heads, choice["lambda"])


def choice_path() -> Path:
    return results_dir() / AGREE / "choice.json"


def load_choice():
    p = choice_path()
    return json.loads(p.read_text()) if p.is_file() else None


def agree_grid(train, val):
    """Amendment 2: each finished seed's validation results at every lambda (grid/l<lambda>/), then,
    once, the choice: the lambda of the highest mean MAP@5 over the seeds finished, ties to the smaller."""
    from .infonce import embeddings
    preset = PRESETS[PRESET]
    view = NovelView(val, K)
    for s in SEEDS:
        got = _model(AGREE, s, preset)
        if got is None:
            continue
        model, heads = got
        feats = None
        for lam in LAMBDAS:
            out = results_dir() / AGREE / "grid" / f"l{lam:g}" / f"seed{s}" / "val_k5_novel.npz"
            if out.is_file():
                continue
            if feats is None:
                feats = {sp: embeddings(model, train, val[sp]) for sp in ("train", "test")}
            save_results(out, novel_results(_Joint, {sp: agreement(f, heads, lam) for sp, f in feats.items()}, view),
                         view)
            print(f"{AGREE} seed {s} lambda {lam:g}: {out.name}")
    if load_choice() is None:
        scores = grid_scores()
        if scores:
            seeds = sorted(set.intersection(*(set(v["seeds"]) for v in scores.values())))
            best = max(LAMBDAS, key=lambda lam: (round(scores[f"{lam:g}"]["map_at_5"], 12), -lam))
            choice_path().parent.mkdir(parents=True, exist_ok=True)
            choice_path().write_text(json.dumps({"lambda": best, "seeds": seeds, "grid": scores}, indent=1,
                                                sort_keys=True) + "\n")
            print(f"{AGREE}: lambda {best:g} chosen on validation objects, seeds {seeds}")


def grid_scores() -> dict:
    """{lambda: {"map_at_5": mean over configurations and seeds, "seeds"}} of the saved grid."""
    out = {}
    for lam in LAMBDAS:
        runs = {}
        for s in SEEDS:
            p = results_dir() / AGREE / "grid" / f"l{lam:g}" / f"seed{s}" / "val_k5_novel.npz"
            if p.is_file():
                runs[s] = load_results(p)
        if runs:
            v, _ = known_values(runs)
            out[f"{lam:g}"] = {"map_at_5": float(v.mean(1).mean()), "seeds": sorted(runs)}
    return out


class _Joint:
    @staticmethod
    def embed(feats, side, config=None):
        from .infonce import JointSpace
        return JointSpace.embed(feats, side, config)


# ----------------------------------------------------------------- statistics
def _weights(n_resamples, n, rng):
    """[R+1, n] draw counts, the point (all ones) first."""
    w = np.zeros((n_resamples + 1, n))
    w[0] = 1
    d = rng.integers(0, n, (n_resamples, n))
    np.add.at(w, (np.repeat(np.arange(1, n_resamples + 1), n), d.ravel()), 1.0)
    return w


def seeds_and_objects(values, objects, n_seeds_draw=None, seed=0):
    """values [S, Nq] (per-query, one row per training seed): [R+1] statistics of the query-weighted
    mean under draws of objects (clustered) and seeds, with replacement; the point first."""
    values = np.asarray(values, np.float64)
    rng = np.random.default_rng(seed)
    objs, inv = np.unique(objects, return_inverse=True)
    wo = _weights(N_RESAMPLES, len(objs), rng)[:, inv]              # [R+1, Nq]
    ws = _weights(N_RESAMPLES, values.shape[0], rng)               # [R+1, S]
    num = np.einsum("rs,sq,rq->r", ws, values, wo)
    return num / (ws.sum(1) * wo.sum(1))


def interval(stats) -> dict:
    lo, hi = np.quantile(stats[1:], [(1 - LEVEL) / 2, (1 + LEVEL) / 2])
    return {"value": float(stats[0]), "lo": float(lo), "hi": float(hi)}


def auroc_stats(runs, seed=0):
    """[R+1] unknown-object AUROC (nearest distance), mean over configurations, objects (known and
    unknown apart) and seeds drawn."""
    from .ow_report import _auroc_resampled
    _, extra = runs[0]
    unk, lab = extra["unknown"], extra["query_labels"]
    rng = np.random.default_rng(seed)
    nk, nu = len(np.unique(lab[~unk])), len(np.unique(lab[unk]))
    dk, du = rng.integers(0, nk, (N_RESAMPLES, nk)), rng.integers(0, nu, (N_RESAMPLES, nu))
    per_seed = np.array([np.mean([_auroc_resampled(-r[c]["nearest"][~unk], -r[c]["nearest"][unk], lab[~unk],
                                                   lab[unk], dk, du) for c in CONFIGURATIONS], 0) for r, _ in runs])
    ws = _weights(N_RESAMPLES, len(runs), rng)
    return (ws * per_seed.T).sum(1) / ws.sum(1)


def load_runs(method, job, seeds=SEEDS):
    out = {}
    for s in seeds:
        p = result_path(method, s, job)
        if p.is_file():
            out[s] = load_results(p)
    return out


def known_values(runs, field="ap_k"):
    """([S, Nq_known] per-query means over configurations, query objects) of the enrolled objects' queries."""
    _, extra = next(iter(runs.values()))
    known = ~extra["unknown"] if "unknown" in extra else np.ones(len(extra["query_labels"]), bool)
    v = np.array([np.mean([r[c][field][known] for c in CONFIGURATIONS], 0) for r, _ in runs.values()])
    return v, extra["query_labels"][known]


def method_summary(method, job):
    runs = load_runs(method, job)
    if not runs:
        return None
    v, objs = known_values(runs)
    extra = next(iter(runs.values()))[1]
    known = ~extra["unknown"] if "unknown" in extra else np.ones(len(extra["query_labels"]), bool)
    out = {"seeds": sorted(runs), "map_at_5": interval(seeds_and_objects(v, objs)),
           "map_at_5_reference": interval(seeds_and_objects(known_values(runs, "ap_k_ref")[0], objs)),
           "recall_at_1": interval(seeds_and_objects(known_values(runs, "hit_1")[0], objs)),
           "per_config": {c: float(np.mean([r[c]["ap_k"][known].mean() for r, _ in runs.values()]))
                          for c in CONFIGURATIONS}}
    if "unknown" in next(iter(runs.values()))[1]:
        out["auroc"] = interval(auroc_stats(list(runs.values())))
    return out


def paired(a, b, job):
    """a minus b, mean MAP@5 over configurations, on the seeds both have; None until both have one."""
    ra, rb = load_runs(a, job), load_runs(b, job)
    common = sorted(set(ra) & set(rb))
    if not common:
        return None
    va, objs = known_values({s: ra[s] for s in common})
    vb, _ = known_values({s: rb[s] for s in common})
    iv = interval(seeds_and_objects(va - vb, objs))
    return dict(iv, seeds=common, excludes_zero=bool(iv["lo"] > 0 or iv["hi"] < 0))


def versus_shipped(method, job):
    """Amendment 3's shipping rule: `method` (every seed it has) minus its bundle row (`shipped`, or
    amendment 9's AGAINST; one row, paired with each seed), mean MAP@5 over configurations, objects and
    seeds resampled; None until both have results."""
    row = AGAINST.get(method, SHIPPED)
    ra, rb = load_runs(method, job), load_runs(row, job)
    if not ra or not rb:
        return None
    va, objs = known_values(ra)
    vb, _ = known_values(rb)
    iv = interval(seeds_and_objects(va - vb, objs))
    return dict(iv, seeds=sorted(ra), against=row, excludes_zero=bool(iv["lo"] > 0 or iv["hi"] < 0))


def negated(d):
    """A paired difference a minus b as b minus a (its interval mirrored); None stays None."""
    return None if d is None else dict(d, value=-d["value"], lo=-d["hi"], hi=-d["lo"])


def rust_check(job):
    """Amendment 3's Rust check: `vat-cmr eval --out <runs>/v2/shipped/<job>_rust.json` against the shipped
    row, MAP@5 per configuration; None until both exist."""
    p = results_dir() / SHIPPED / f"{job}_rust.json"
    s = method_summary(SHIPPED, f"{job}_k5_novel")
    if not p.is_file() or s is None:
        return None
    rust = json.loads(p.read_text())
    diff = {c: abs(rust[c]["map_at_5"] - s["per_config"][c]) for c in CONFIGURATIONS}
    return {"max_abs_difference": max(diff.values()), "holds": max(diff.values()) <= 0.005,
            "rust_mean_map_at_5": float(np.mean([rust[c]["map_at_5"] for c in CONFIGURATIONS])),
            "rust_mean_auroc": float(np.mean([rust[c]["open_set"]["auroc"] for c in CONFIGURATIONS]))}


def curve(method, seed=0):
    """Validation mean MAP@5 of every pass of a finished run, or None."""
    st = finished(method, seed)
    return None if st is None else [round(h["val_objects_map5"], 6) for h in st["history"]]


def _against(d, incumbent):
    """A paired difference, naming its incumbent where it is not v2's first (amendment 6)."""
    return d if d is None or incumbent == INCUMBENT else dict(d, against=incumbent)


def build_report() -> dict:
    rep = {"protocol": "onnx/PROTOCOL.md, Protocol v2", "catalogues": CATALOGUES, "k": K, "methods": {},
           "oracles": {}, "paired_vs_incumbent": {}}
    rules = {m: ruled(m) for m in METHODS}   # each 30-pass method reads its checkpoints once
    for split in ("val", "test"):
        if (data(split) / "manifest.json").is_file():
            rep["oracles"][split] = oracles(data(split), K)
    for m, label in METHODS.items():
        rep["methods"][m] = {"label": label}
        for job in ("val_k5_novel", "val_robot_k5_novel", "train_new_samples", "train150_new_samples", "test_k5_novel", "test_robot_k5_novel", "test_harsh_k5_novel"):
            s = method_summary(m, job)
            if s is not None:
                rep["methods"][m][job] = s
        against = AGAINST.get(m) or (INCUMBENT_30 if m in STUDY else SCREEN.get(m, INCUMBENT))
        pair = versus_shipped if m in AGAINST else lambda a, j: paired(a, against, j)
        if m != against and m not in BUNDLE_ROWS and m not in ALL_BASELINES and (rules[m] or m in SCREEN):
            rep["paired_vs_incumbent"][m] = {j: _against(pair(m, j), against) for j in ("val_k5_novel", "test_k5_novel")}
    rep["agree_choice"] = load_choice()
    rep["versus_shipped"] = {m: versus_shipped(m, "val_k5_novel") for m in METHODS
                             if m not in BUNDLE_ROWS and m not in ALL_BASELINES and rules[m]}
    # amendment 11: the incumbent minus each baseline at the frozen budget
    rep["incumbent_vs_baselines"] = {b: {j: paired(INCUMBENT, b, j) for j in ("val_k5_novel", "test_k5_novel")}
                                     for b in BASELINES}
    # amendment 17: the shipped bundles minus each baseline trained at their budget (its AGAINST row)
    rep["shipped_vs_baselines"] = {b: {j: negated(versus_shipped(b, j)) for j in ("val_k5_novel", "test_k5_novel")}
                                   for b in SHIPPED_BUDGET_BASELINES}
    # amendment 20: a method minus each baseline trained at its budget, both seeds of each side
    rep["method_vs_baselines"] = {b: {j: paired(m, b, j) for j in ("val_k5_novel", "test_k5_novel")}
                                  for b, (m, _) in METHOD_BUDGET_BASELINES.items()}
    curves = {m: curve(m) for m in STUDY}   # each reads its checkpoint once
    rep["study_curves"] = {m: c for m, c in curves.items() if c is not None}
    rep["study_vs_10_passes"] = {m: paired(m, m.removesuffix("_e30"), "val_k5_novel") for m in rep["study_curves"]
                                 if m.endswith("_e30") and not REGISTRY[m].continues}   # 15-pass runs have no 10-pass state
    # amendment 21: each continued run minus the run it continues (both seeds, paired)
    rep["study_vs_15_passes"] = {m: paired(m, REGISTRY[m].continues, "val_k5_novel") for m in rep["study_curves"]
                                 if REGISTRY[m].continues}
    rep["rust_check"] = {j: rust_check(j) for j in ("val", "test")}
    # amendment 20: each demo gate read, from demogate's summaries
    rep["demo_gates"] = {p.stem: json.loads(p.read_text()) for p in sorted((results_dir() / "demo_gate").glob("*_vs_*.json"))}
    return rep


def merged(committed, now):
    """Amendment 9: the report from this run's results, each entry the run could not compute (None or
    absent: its saved results were lost) taken from the committed report; keys of methods in METHODS'
    order, others in this run's order first."""
    if isinstance(committed, dict) and isinstance(now, dict):
        keys = list(now) + [k for k in committed if k not in now]
        if all(k in METHODS for k in keys):
            keys.sort(key=list(METHODS).index)
        return {k: merged(committed.get(k), now.get(k)) for k in keys}
    return committed if now is None else now


def current_report(folder=RESULTS) -> dict:
    """This run's report over the committed one in `folder` (merged: rows whose results were lost stay)."""
    old = Path(folder) / "protocol_v2.json"
    return merged(json.loads(old.read_text()) if old.is_file() else {}, build_report())


def ship_choice(rep) -> tuple:
    """Amendment 3's shipping rule: (method, seed, run, training catalogue) of the v2 method whose paired
    validation difference against `shipped` lies above 0, at its finished seed with the highest validation
    mean MAP@5. Raises SystemExit where none does, or where several do (the protocol names no order)."""
    now = [r for r in BUNDLE_ROWS if holds(r)]   # amendment 9: only a difference against the bundles there now
    passing = [m for m, d in rep["versus_shipped"].items()
               if d is not None and d["lo"] > 0 and d.get("against", SHIPPED) in now and m not in NOT_SHIPPED]
    if not passing:
        raise SystemExit("no v2 method to ship (none lies above 0 against the bundles onnx/models holds, "
                         "outside NOT_SHIPPED): they stay")
    if len(passing) > 1:
        raise SystemExit(f"several v2 methods pass the shipping rule ({', '.join(passing)}); the protocol orders none")
    m = passing[0]
    if m in RUN_OF:
        raise SystemExit(f"{m} re-ranks another method's runs; only one-space encoders export")
    return best_seed(m)


def best_seed(m) -> tuple:
    """(method, seed, run, training catalogue) of a method's finished seed with the highest validation mean MAP@5."""
    runs = load_runs(m, "val_k5_novel")
    v, _ = known_values(runs)
    seed = sorted(runs)[int(np.argmax(v.mean(1)))]
    return m, seed, f"v2_{m}_seed{seed}", data(TRAINED_ON.get(m, "train"))


# amendments 10, 14: the candidate for onnx/models/robust, and the method those bundles hold (amendment 10's)
ROBUST, ROBUST_NOW = "supcon_patch3_widest_aug_e30", "supcon_patch3_wider_aug_e30"


def robust_choice(rep, models_dir=None) -> tuple:
    """Amendment 10's robust set: ROBUST's best validation seed replaces onnx/models/robust where it did not
    ship and its nominal and robot validation means both lie above ROBUST_NOW's; SystemExit otherwise."""
    from vatcmr.data import manifest_sha256
    if trained_on(models_dir) == manifest_sha256(data(TRAINED_ON[ROBUST])):
        raise SystemExit(f"{ROBUST} is onnx/models now: the robust set stays")
    for job in ("val_k5_novel", "val_robot_k5_novel"):
        new, now = (rep["methods"].get(m, {}).get(job, {}).get("map_at_5", {}).get("value") for m in (ROBUST, ROBUST_NOW))
        if new is None or now is None:
            raise SystemExit(f"no {job} mean of {ROBUST if new is None else ROBUST_NOW}: the robust set stays")
        if not new > now:
            raise SystemExit(f"{ROBUST} {new:.3f} is not above {ROBUST_NOW} {now:.3f} on {job}: the robust set stays")
    return best_seed(ROBUST)


# amendment 10's gates: (ranking, catalogue) pairs on which the candidate may not fall below the shipped bundles
GATES = (("all", "graded_val_seed11"), ("cross_modal", "graded_val_seed11_robot"), ("all", "graded_val_seed11_robot"))


def rust_mean(path, ranking) -> float:
    """Mean MAP@5 over the configurations of one ranking in a `vat-cmr eval --evidence both --out` file."""
    table = json.loads(Path(path).read_text())[ranking]
    return float(np.mean([table[c]["map_at_5"] for c in CONFIGURATIONS]))


def gates(folder) -> dict:
    """Amendment 10: the candidate's and the shipped bundles' means on each gate, from
    `<folder>/{candidate,shipped}_<catalogue>.json`, and whether the candidate falls below on none."""
    rows = []
    for ranking, cat in GATES:
        cand, ship = (rust_mean(Path(folder) / f"{who}_{cat}.json", ranking) for who in ("candidate", "shipped"))
        rows.append({"ranking": ranking, "catalogue": cat, "candidate": cand, "shipped": ship, "holds": cand >= ship})
    return {"gates": rows, "pass": all(r["holds"] for r in rows)}


VERDICT_VIEWS = ("graded_val_seed11", "graded_val_seed11_robot", "graded_test_seed12", "graded_test_seed12_robot")
# amendment 15's thresholds, and amendment 18's robot sensing profile
VERDICT_THRESHOLDS = ("nominal", "pooled", "robot_profile")


def verdicts(folder, rankings=("all",)) -> list:
    """Amendments 15 and 18: for each threshold (VERDICT_THRESHOLDS), view and ranking, the mean over the twelve
    configurations of the shares of known queries accepted and unknown ones rejected by the stored thresholds, from
    each `<folder>/<threshold>_<catalogue>.json` there is (`vat-cmr eval --evidence both --out`, no calibration)."""
    rows = []
    for how in VERDICT_THRESHOLDS:
        for cat in VERDICT_VIEWS:
            path = Path(folder) / f"{how}_{cat}.json"
            if not path.is_file():
                continue
            for ranking in rankings:
                table = json.loads(path.read_text())[ranking]
                missing = [c for c in CONFIGURATIONS if "at_bundle_threshold" not in table.get(c, {}).get("open_set", {})]
                if missing:
                    raise SystemExit(f"{path}: no {ranking} verdicts of stored thresholds for {', '.join(missing)} "
                                     "(scored while calibrating, or without --unknown-objects?)")
                at = [table[c]["open_set"]["at_bundle_threshold"] for c in CONFIGURATIONS]
                rows.append({"threshold": how, "catalogue": cat, "ranking": ranking,
                             "known_accepted": float(np.mean([v["known_accepted"] for v in at])),
                             "unknown_rejected": float(np.mean([v["unknown_rejected"] for v in at]))})
    if not rows:
        raise SystemExit(f"{folder}: no <threshold>_<catalogue>.json of {', '.join(VERDICT_THRESHOLDS)} x {', '.join(VERDICT_VIEWS)}")
    return rows


# ----------------------------------------------------------------- the report
def fmt(iv, d=3):
    return f"{iv['value']:.{d}f} [{iv['lo']:.{d}f}, {iv['hi']:.{d}f}]"


def signed(iv) -> str:
    """A difference and its interval, signed ("-" where there is none)."""
    return "-" if iv is None else f"{iv['value']:+.3f} [{iv['lo']:+.3f}, {iv['hi']:+.3f}]"


SHORT = {"vision": "V", "touch": "T", "audio": "A"}


def short(c):
    q, r = c.split("->")
    return "->".join("".join(SHORT[m] for m in side.split("+")) for side in (q, r))


def oracle_lines(o, split):
    head = "| observer | " + " | ".join(short(c) for c in CONFIGURATIONS) + " | mean | Recall@1 | unknown AUROC |"
    rows = [head, "|" + "---|" * (len(CONFIGURATIONS) + 4)]
    cat = o["category"]
    rows.append("| category oracle (kind, material) | " + " | ".join(f"{cat['map_at_5']:.3f}" for _ in CONFIGURATIONS)
                + f" | {cat['map_at_5']:.3f} | {cat['recall_at_1']:.3f} | {cat['auroc']:.3f} |")
    ps = o["per_sense"]
    mean = o["per_sense_mean"]
    rows.append("| per-sense category observer | " + " | ".join(f"{ps[c]['map_at_5']:.3f}" for c in CONFIGURATIONS)
                + f" | {mean['map_at_5']:.3f} | {mean['recall_at_1']:.3f} | {mean['auroc']:.3f} |")
    if "per_sense_grade" in o:
        pg, gm = o["per_sense_grade"], o["per_sense_grade_mean"]
        rows.append("| per-sense observer, categories and grade (exact: a ceiling) | "
                    + " | ".join(f"{pg[c]['map_at_5']:.3f}" for c in CONFIGURATIONS)
                    + f" | {gm['map_at_5']:.3f} | {gm['recall_at_1']:.3f} | - |")
    return [f"Oracles on the {split} objects (exact expectations from the manifest; MAP@5 under both normalisers "
            "is the same at K = 5):", ""] + rows + [""]


def method_lines(rep, job, title):
    rows = [f"## {title}", "",
            "| method | seeds | " + " | ".join(short(c) for c in CONFIGURATIONS) + " | mean MAP@5 [95% CI] | Recall@1 | unknown AUROC |",
            "|" + "---|" * (len(CONFIGURATIONS) + 5)]
    for m, r in rep["methods"].items():
        s = r.get(job)
        if s is None and (m in STUDY or m in SCREEN) and job.startswith("test"):
            continue   # amendments 4, 7: no test object for the budget study or the screen
        if s is None and job == "train150_new_samples" and m not in NEW_SAMPLES_OF:
            continue   # the others' row is the table above
        if s is None and job == "train_new_samples" and NEW_SAMPLES_OF.get(m, "train") is None:
            continue   # amendment 10: no test samples of its own objects; its row is the next table's
        if s is None:
            rows.append(f"| {r['label']} | not run | " + " | ".join("" for _ in CONFIGURATIONS) + " | | | |")
            continue
        auroc = fmt(s["auroc"]) if "auroc" in s else "-"
        rows.append(f"| {r['label']} | {', '.join(map(str, s['seeds']))} | "
                    + " | ".join(f"{s['per_config'][c]:.3f}" for c in CONFIGURATIONS)
                    + f" | {fmt(s['map_at_5'])} | {fmt(s['recall_at_1'])} | {auroc} |")
    return rows + [""]


def paired_lines(rep, job, where):
    rows = [f"Each method minus the incumbent ({INCUMBENT}), {where}, mean MAP@5 over configurations, paired, "
            "objects and seeds resampled:", "", "| method | seeds | difference [95% CI] | above 0 (tie rule) |", "|---|---|---|---|"]
    for m, d in rep["paired_vs_incumbent"].items():
        x = d.get(job)
        if x is None:
            continue
        name = f"{m} (minus {x['against']})" if "against" in x else m
        name += " (a screen: no rule)" if m in SCREEN else ""
        rows.append(f"| {name} | {', '.join(map(str, x['seeds']))} | {signed(x)} | "
                    f"{'yes' if x['lo'] > 0 else 'no'} |")
    return rows + [""]


def shipped_lines(rep) -> list:
    """Amendment 3's shipping rule on validation objects: each v2 method minus the shipped bundles."""
    rows = [(m, d) for m, d in rep.get("versus_shipped", {}).items() if d is not None]
    if not rows:
        return []
    out = rust_lines(rep, "val")
    out += ["Amendment 3's shipping rule: each v2 method minus the shipped bundles (`shipped`, or the row named), "
            "validation objects, mean MAP@5, objects and seeds resampled; a v2 run replaces `onnx/models` only when "
            "this lies above 0:", "", "| method | seeds | difference [95% CI] | replaces onnx/models |", "|---|---|---|---|"]
    name = lambda m, d: f"{m} (minus {d['against']})" if "against" in d else m
    out += [f"| {name(m, d)} | {', '.join(map(str, d['seeds']))} | {signed(d)} | "
            f"{'yes' if d['lo'] > 0 else 'no'} |" for m, d in rows]
    return out + [""]


def rust_lines(rep, job) -> list:
    r = rep.get("rust_check", {}).get(job)
    if r is None:
        return []
    return [f"The Rust check (amendment 3): `vat-cmr eval --unknown-objects 10` on the shipped bundles gives mean "
            f"MAP@5 {r['rust_mean_map_at_5']:.3f} and unknown AUROC {r['rust_mean_auroc']:.3f}; its largest "
            f"difference from the `shipped` row is {r['max_abs_difference']:.4f} on one configuration (tolerance "
            f"0.005: {'holds' if r['holds'] else 'FAILS'}).", ""]


def curve_lines(curves, versus=None, versus_15=None) -> list:
    """Amendment 4's validation curves, pass by pass, each run minus its 10-pass state (paired), and
    amendment 21's continued runs minus their 15-pass runs (both seeds, paired)."""
    if not curves:
        return []
    out = ["Amendment 4's budget study: validation mean MAP@5 after each pass (seed 0; the first 10 passes are "
           "the 10-pass runs'):", "", "| run | " + " | ".join(str(i + 1) for i in range(max(map(len, curves.values()))))
           + " | kept |", "|---|" + "---|" * (max(map(len, curves.values())) + 1)]
    for m, c in curves.items():
        best = int(np.argmax(c))
        out.append(f"| {m} | " + " | ".join(f"{v:.3f}" for v in c) + f" | pass {best + 1}: {c[best]:.3f} |")
    rows = [(m, d) for m, d in (versus or {}).items() if d is not None]
    if rows:
        out += ["", "Each 30-pass run minus its 10-pass state (the kept pass of each), validation objects, paired, "
                "objects resampled (one seed):", "", "| run | difference [95% CI] |", "|---|---|"]
        out += [f"| {m} | {signed(d)} |" for m, d in rows]
    rows = [(m, d) for m, d in (versus_15 or {}).items() if d is not None]
    if rows:
        out += ["", "Each continued run minus the 15-pass run it continues (the kept pass of each), validation "
                "objects, paired, objects and seeds resampled (amendment 21; not a rule):", "",
                "| run | minus | difference [95% CI] |", "|---|---|---|"]
        out += [f"| {m} | {REGISTRY[m].continues} | {signed(d)} |" for m, d in rows]
    return out + [""]


def grid_lines(choice) -> list:
    """Amendment 2's lambda grid on validation objects and the choice, once made."""
    if choice is None:
        return []
    rows = [f"Amendment 2's lambda ({AGREE}), mean MAP@5 on the validation objects at the seeds finished when "
            f"it was chosen ({', '.join(map(str, choice['seeds']))}); chosen: **{choice['lambda']:g}**:", "",
            "| lambda | " + " | ".join(choice["grid"]) + " |", "|---|" + "---|" * len(choice["grid"]),
            "| mean MAP@5 | " + " | ".join(f"{v['map_at_5']:.3f}" for v in choice["grid"].values()) + " |"]
    return rows + [""]


def targets(rep, job) -> list:
    """Issue 29's targets for each method with results on `job` (novel objects): rows of
    (target, value, met) with the amount missed."""
    split = "test" if job.startswith("test") else "val"
    oracle = rep["oracles"].get(split, {}).get("category", {}).get("map_at_5")
    robot_job = job.replace("_k5_novel", "_robot_k5_novel")
    rows = ["| method | mean MAP@5 >= max(0.70, 0.9 x category oracle) | every configuration >= 0.5 | "
            "unknown AUROC >= 0.9 | robot / nominal >= 0.8 | new samples of training objects >= 0.85 |",
            "|---|---|---|---|---|---|"]
    for m, r in rep["methods"].items():
        s = r.get(job)
        if s is None:
            continue
        want = max(0.70, 0.9 * oracle) if oracle is not None else 0.70
        worst = min(s["per_config"].values())
        # the addendum to amendments 7, 8: the 150-object gallery the target was set on, where a method has both
        new = r.get("train150_new_samples", r.get("train_new_samples", {})).get("map_at_5", {}).get("value")
        robot = r.get(robot_job, {}).get("map_at_5", {}).get("value")
        cell = lambda v, t: f"{v:.3f} ({'met' if v >= t else f'missed by {t - v:.3f}'})"
        rows.append(f"| {m} | {cell(s['map_at_5']['value'], want)} (target {want:.3f}) | {cell(worst, 0.5)} | "
                    f"{cell(s['auroc']['value'], 0.9) if 'auroc' in s else '-'} | "
                    f"{cell(robot / s['map_at_5']['value'], 0.8) if robot is not None else '-'} | "
                    f"{cell(new, 0.85) if new is not None else '-'} |")
    return [f"Issue 29's targets on the {'test' if split == 'test' else 'validation'} objects:", ""] + rows + [""]


def markdown(rep) -> str:
    out = ["# Protocol v2: novel objects of world `graded`, oracles beside every method", "",
           "Generated by `onnx/protocol_v2.sh report` (`python -m vatcmr_train v2 report`) from the per-query results "
           "that `python -m vatcmr_train v2 evaluate` saved; protocol: onnx/PROTOCOL.md, \"Protocol v2\". "
           "Catalogues: " + ", ".join(f"{k} `{v}`" for k, v in CATALOGUES.items()) + ". K = 5, the last 10 objects "
           "by id never enrolled, the paper's cross-modal ranking, nominal sensing unless named. Intervals: 95% "
           "percentile bootstrap, 2,000 draws of objects (clustered) and training seeds together.", ""]
    if "val" in rep["oracles"]:
        out += oracle_lines(rep["oracles"]["val"], "validation")
    out += method_lines(rep, "val_k5_novel", "Validation objects (seed 11)")
    out += paired_lines(rep, "val_k5_novel", "validation objects")
    out += grid_lines(rep.get("agree_choice"))
    out += curve_lines(rep.get("study_curves", {}), rep.get("study_vs_10_passes", {}), rep.get("study_vs_15_passes", {}))
    out += shipped_lines(rep)
    out += targets(rep, "val_k5_novel")
    out += method_lines(rep, "val_robot_k5_novel", "Validation objects under `robot` sensing (amendment 5)")
    out += method_lines(rep, "train_new_samples", "New samples of the training objects (seed 0's test split; "
                        "issue 29's target 0.85; the `wide` and `wider` rows: their own 510 or 1,020 objects', "
                        "larger galleries, not comparable, amendments 7 and 8)")
    out += method_lines(rep, "train150_new_samples", "New samples of `graded_train_seed0`'s 150 objects, which the "
                        "`wide` and `wider` catalogues contain (the addendum to amendments 7 and 8; the gallery of "
                        "the rows above)")
    if any("test_k5_novel" in r for r in rep["methods"].values()):
        if "test" in rep["oracles"]:
            out += oracle_lines(rep["oracles"]["test"], "test")
        out += method_lines(rep, "test_k5_novel", "Test objects (seed 12), once")
        out += rust_lines(rep, "test")
        out += paired_lines(rep, "test_k5_novel", "test objects")
        out += targets(rep, "test_k5_novel")
        out += method_lines(rep, "test_robot_k5_novel", "Test objects under `robot` sensing")
        out += method_lines(rep, "test_harsh_k5_novel", "Test objects under `harsh` sensing")
    else:
        out += ["The test objects (seed 12) are not rendered yet: they are scored once a choice on validation "
                "objects is made (`onnx/protocol_v2.sh test`).", ""]
    out += baseline_lines(rep)
    out += shipped_budget_lines(rep)
    out += method_budget_lines(rep)
    for name, g in rep.get("demo_gates", {}).items():
        out += [f"## The demo gate: {name.replace('_vs_', ' against ')} (amendment 20)", "",
                "`vat-cmr demo` as a user runs it (8 objects enrolled through /enroll, 5 observations each, 2 never "
                "enrolled, nominal sensing, every sense), on ten groups of ten validation objects (object seed 11) and "
                "once on the demo's own objects (seed 9, not read by the rule); shares of the queries:", "",
                *demo_gate.lines(g), ""]
    return "\n".join(out)


def baseline_table(rows) -> list:
    """The table of paired differences against baselines ({baseline: {job: difference}}), header first."""
    out = ["| baseline | seeds | validation objects | test objects | above 0 on test |", "|---|---|---|---|---|"]
    for b, d in rows.items():
        t = d.get("test_k5_novel")
        out.append(f"| {b} | {', '.join(map(str, d['val_k5_novel']['seeds']))} | {signed(d['val_k5_novel'])} | "
                   f"{signed(t)} | {'-' if t is None else ('yes' if t['lo'] > 0 else 'no')} |")
    return out


def baseline_lines(rep) -> list:
    """Amendment 11: the incumbent minus each baseline, and issue 29's "above every baseline" on the test objects."""
    rows = {b: d for b, d in rep.get("incumbent_vs_baselines", {}).items() if d and d.get("val_k5_novel")}
    if not rows:
        return ["Baselines at the same budget (InfoNCE, the paper-literal VAT-CMR, the ObjectFolder-style model) have "
                "not run under protocol v2 yet.", ""]
    out = ["## Baselines at v2's frozen budget (amendment 11)", "",
           f"The incumbent method ({INCUMBENT}) minus each baseline, all trained on `{CATALOGUES['train']}` (150 "
           "objects) for 10 passes with the `robot-patch3` encoders; mean MAP@5 over configurations, paired, objects "
           f"and the seeds both have resampled. The {INCUMBENT} rows of every table are amendment 11's retrained "
           "seeds; the earlier methods' differences against it keep the values measured with its lost runs:", "",
           *baseline_table(rows)]
    tests = {b: d.get("test_k5_novel") for b, d in rows.items()}
    if len(tests) == len(BASELINES) and all(tests.values()):
        below = [b for b, t in tests.items() if t["lo"] <= 0]
        out += ["", "Issue 29's target, the method above every baseline on the test objects with an interval that "
                "excludes 0: " + ("**met**." if not below else
                                  f"**not met**: no interval above 0 against {', '.join(below)} "
                                  f"({'; '.join(f'{b} {signed(tests[b])}' for b in below)}).")]
    return out + [""]


def shipped_budget_lines(rep) -> list:
    """Amendment 17: the shipped bundles minus each baseline trained at their budget, and issue 29's target read
    with it (that baseline at the shipped budget, the others at the frozen one)."""
    rows = {b: d for b, d in rep.get("shipped_vs_baselines", {}).items() if d and d.get("val_k5_novel")}
    if not rows:
        return []
    out = ["## A baseline at the shipped bundles' budget (amendment 17)", "",
           "The shipped bundles (`shipped_wide_e30`, one row: supcon_patch3_wide_e30 seed 0) minus each baseline "
           f"trained on `{CATALOGUES['train_wide']}` (510 objects x 50 samples) for 30 passes; mean MAP@5 over "
           "configurations, paired, objects and the baseline's seeds resampled:", "",
           *baseline_table(rows)]
    read = {b: (d.get("test_k5_novel"), "the shipped budget") for b, d in rows.items()}
    return out + budget_target(rep, read, {SHIPPED_BUDGET_BASELINES[b] for b in rows}, "the shipped method") + [""]


def budget_target(rep, read, stood_for, who) -> list:
    """Issue 29's "above every baseline" for `who`: the baselines of `read` ({baseline: (test difference, the budget
    it was run at)}) and v2's frozen-budget baselines (amendment 11) that none of them stands for; no line until
    every difference is on the test objects."""
    frozen = rep.get("incumbent_vs_baselines", {})
    read = dict(read, **{b: ((frozen.get(b) or {}).get("test_k5_novel"), "v2's frozen budget")
                         for b in BASELINES if b not in stood_for})
    if not all(t is not None for t, _ in read.values()):
        return []
    below = [f"{b} {signed(t)} ({where})" for b, (t, where) in read.items() if t["lo"] <= 0]
    return ["", f"Issue 29's target, {who} above every baseline on the test objects with an interval that excludes 0, "
            "each baseline at the largest budget it was run at: " +
            ("**met**." if not below else f"**not met**: {'; '.join(below)}.")]


def method_budget_lines(rep) -> list:
    """Amendment 20: a method minus each baseline trained at its budget, and issue 29's target for that method
    read with it (the baseline it stands for replaced, the others at v2's frozen budget)."""
    rows = {b: d for b, d in rep.get("method_vs_baselines", {}).items() if d and d.get("val_k5_novel")}
    out = []
    for b, d in rows.items():
        m, stands_for = METHOD_BUDGET_BASELINES[b]
        out += [f"## A baseline at {m}'s budget (amendment {BUDGET_AMENDMENT[b]})", "",
                f"{m} (both seeds) minus {b}, trained on `{CATALOGUES[REGISTRY[b].trained_on]}` for "
                f"{REGISTRY[b].passes} passes; mean MAP@5 over configurations, paired, objects and the seeds both have "
                "resampled:", "", *baseline_table({b: d})]
        out += budget_target(rep, {b: (d.get("test_k5_novel"), f"{m}'s budget")}, {stands_for}, m) + [""]
    return out


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train v2", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stage", choices=["evaluate", "report", "oracles", "ship-choice", "gates", "robust-choice", "verdicts",
                                     "demo-gate"])
    p.add_argument("--dir", type=Path, help="gates, verdicts: the folder of onnx/protocol_v2.sh ship's (pooled's, profile's) "
                   "eval files; demo-gate: of demogate's transcripts")
    p.add_argument("--candidate", help="demo-gate: the candidate model set's name (a folder under --dir)")
    p.add_argument("--incumbent", help="demo-gate: the incumbent model set's name")
    p.add_argument("--rankings", default="all", help="verdicts: the rankings read, comma-separated (all, cross_modal)")
    p.add_argument("--split", choices=["val", "test"], default="val")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--out", type=Path, default=RESULTS)
    a = p.parse_args(argv)
    set_threads(a.threads)
    if a.stage == "evaluate":
        evaluate(a.split)
    elif a.stage == "oracles":
        print(json.dumps({s: oracles(data(s), K) for s in ("val", "test") if (data(s) / "manifest.json").is_file()},
                         indent=1))
    elif a.stage == "gates":   # onnx/protocol_v2.sh ship: exit 0 where the candidate passes amendment 10's gates
        g = gates(a.dir)
        (a.dir / "gates.json").write_text(json.dumps(g, indent=1) + "\n")
        for r in g["gates"]:
            print(f"{r['ranking']} on {r['catalogue']}: candidate {r['candidate']:.4f}, shipped {r['shipped']:.4f}: "
                  f"{'holds' if r['holds'] else 'falls'}")
        if not g["pass"]:
            raise SystemExit(f"amendment 10: the candidate falls below the shipped bundles on a gate ({a.dir / 'gates.json'})")
    elif a.stage == "verdicts":   # onnx/protocol_v2.sh pooled, profile: amendments 15 and 18's tables, printed and beside the files
        rows = verdicts(a.dir, tuple(a.rankings.split(",")))
        lines = ["| threshold read on | catalogue | ranking | known accepted | unknown rejected |", "|---|---|---|---|---|"]
        lines += [f"| {r['threshold']} | {r['catalogue']} | {r['ranking']} | {r['known_accepted']:.3f} | "
                  f"{r['unknown_rejected']:.3f} |" for r in rows]
        (a.dir / "verdicts.md").write_text("\n".join(lines) + "\n")
        print("\n".join(lines))
    elif a.stage == "demo-gate":   # onnx/protocol_v2.sh demogate: amendment 20's gate, beside the transcripts
        if not (a.dir and a.candidate and a.incumbent):
            raise SystemExit("demo-gate needs --dir, --candidate and --incumbent")
        s = demo_gate.summary(a.dir, a.candidate, a.incumbent)
        (a.dir / f"{a.candidate}_vs_{a.incumbent}.json").write_text(json.dumps(s, indent=1) + "\n")
        print("\n".join(demo_gate.lines(s)))
        if not s["rule"]["holds"]:
            raise SystemExit("amendment 20: the candidate gives fewer right answers than the incumbent in the demo gate")
    elif a.stage == "ship-choice":   # onnx/protocol_v2.sh ship: "METHOD SEED RUN CATALOGUE"
        print(*ship_choice(build_report()))
    elif a.stage == "robust-choice":   # onnx/protocol_v2.sh robust: the same answer, for onnx/models/robust
        print(*robust_choice(current_report(a.out)))
    else:
        rep = current_report(a.out)
        (a.out / "protocol_v2.json").write_text(json.dumps(rep, indent=1, sort_keys=True) + "\n")
        (a.out / "protocol_v2.md").write_text(markdown(rep) + "\n")
        print(f"wrote {a.out / 'protocol_v2.md'}")
