"""The open-world benchmark runner (onnx/README.md: the open-world protocol,
amendments 1-4). Stages, each resumable and cached under the runs root
(`ow_gc150/` by default; `ow_<tag>/` for VAT_CMR_OW_TAG=<tag>, `ow/` for catalogue 1.0.0 with VAT_CMR_OW_TAG=):

  features  encoder features of the training and validation catalogues (and
            with --split test the test catalogues), per encoder set and seed: pooled 200-d features, token sequences
            (model.encoder_tokens) and class posteriors (kNN baseline)
  heads     the methods trained on frozen features (triplet fusion heads,
            ObjectFolder-style DSCMR, attribute heads), every setting of the tuning budget on
            seed 0 and the selected setting on the other seeds
  select    every method's settings scored on validation objects (seed 0);
            the chosen settings are written to selection.json
  evaluate  the selected methods on validation objects (and new samples of
            the training objects), then, when asked, on test objects (refused
            for a seed without validation results); per-query results per
            method, seed, catalogue, K and gallery
  report    onnx/results/open_world.{json,md} and the PNGs from those results
  tsne      a t-SNE PNG of the validation (or --split test: test) objects in the
            shipped models' space (the best method on validation, its best seed)

    python -m vatcmr_train ow_bench STAGE [--methods M,...] [--seeds 0,1,2] [--split val|test]

onnx/open_world.sh runs every stage in order, after training the encoders
(`train --only ...` for the `sep` set and, amendment 14, the joint models; `infonce`).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from vatcmr.constants import (BUNDLE_PAIRS, CONFIGURATIONS, MODALITIES, PRESETS, bundle_configurations, parse_config,
                              third_modality)
from vatcmr.model import encoder_tokens

from .common import Logger, run_dir, set_threads, write_json
from .config import LABELS, METHODS, SEED_FREE, SEEDS, current, root, selection_path
from .open_world import KS, NovelView, ReferenceView, mean_map5, novel_results, reference_results, save_results
from .ow_report import main as report, shipped_choice, tsne_path
from .stages import BundleHead, embed_split, train_triplet
from .tensors import load_tensors

HEAD_EPOCHS, HEAD_ANCHORS = 10, 4096          # amendment 3: 1.6 passes over the 25,500 samples
TRIPLET_BATCH, TRIPLET_LR = 64, 1e-4
DSCMR_BATCH, DSCMR_LR = 256, 1e-3
# Which catalogues and encoder preset (config.OpenWorld: VAT_CMR_OW_TAG, by default amendment 12's frozen
# protocol catalogue "gc150"; VAT_CMR_OW_PRESET): read from the configuration, not at import time. These
# names of it stay readable here (ow_bench.CATALOGUES, ...) for the callers that ask this module.
_FROM_CONFIG = {"TAG": "tag", "CATALOGUES": "catalogues", "PRESET": "preset", "PRESET_SUFFIX": "preset_suffix",
                "RUN_PREFIX": "run_prefix", "DATA_ROOT": "data", "JOINT_SPACE": "joint_space"}


def __getattr__(name):
    if name in _FROM_CONFIG:
        return getattr(current().ow, _FROM_CONFIG[name])
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def encoder_run(kind: str, seed: int) -> Path:
    """The run directory of an encoder training (kind "sep", "joint" or a JOINT_SPACE method)."""
    return run_dir(f"{current().ow.run_prefix}ow_{kind}_seed{seed}")


def tensors_of(cat: str):
    ow = current().ow
    return load_tensors(ow.data / ow.catalogues[cat], ow.preset, 2, print)


# ----------------------------------------------------------------- encoder features
# the `sep` set: each modality's cross-entropy encoder stage
SEP_STAGES = {"vision": "pre_vision", "touch": "pre_touch", "audio": "ce_audio"}


def finished_stage(rd: Path, stage: str):
    """A training stage's saved state where it has finished, else None (not saved, or not done)."""
    p = rd / f"{stage}.pt"
    if not p.is_file():
        return None
    st = torch.load(p, map_location="cpu", weights_only=False)
    return st if st.get("done") else None


def _ce_module(rd: Path, stage: str):
    st = finished_stage(rd, stage)
    if st is None:
        raise SystemExit(f"{rd / stage}.pt: stage not finished")
    return st["modules"]


def sep_encoders(seed: int):
    """The `sep` set: each modality's own cross-entropy encoder and head (kept epoch)."""
    from vatcmr.model import make_encoder
    rd = encoder_run("sep", seed)
    encs, heads = {}, {}
    for m, stage in SEP_STAGES.items():
        mods = _ce_module(rd, stage)
        e = make_encoder(m, current().ow.preset)
        e.load_state_dict(mods["encoder"])
        n_classes, dim = mods["head"]["weight"].shape
        h = torch.nn.Linear(dim, n_classes)
        h.load_state_dict(mods["head"])
        encs[m], heads[m] = e.eval(), h.eval()
    return encs, heads


def joint_encoders(seed: int, q: str):
    """Amendment 14: the three encoders of seed's joint cross-entropy model for query modality q (kept epoch)."""
    from vatcmr.model import make_encoder
    mods = _ce_module(encoder_run("joint", seed), f"joint_{q}")
    encs = {}
    for m in MODALITIES:
        encs[m] = make_encoder(m, current().ow.preset)
        encs[m].load_state_dict(mods[f"enc_{m}"])
        encs[m].eval()
    return encs


@torch.no_grad()
def encode_split(encs, heads, norm, split_t, mods=MODALITIES, batch=250, tokens=True):
    """{m: pooled [N,200] f32, m:tok: tokens [N,T,200] f16 (unless not `tokens`), m:post: softmax [N,C] f32}."""
    out = {}
    for m in mods:
        pooled, toks, post = [], [], []
        for s in range(0, split_t.n, batch):
            x = norm.batch(split_t, np.arange(s, min(s + batch, split_t.n)), (m,))[m]
            t = encoder_tokens(encs[m], x)
            p = t.mean(1)
            pooled.append(p.numpy())
            if tokens:
                toks.append(t.numpy().astype(np.float16))
            if heads.get(m) is not None:
                post.append(F.softmax(heads[m](p), dim=1).numpy())
        out[m] = np.concatenate(pooled).astype(np.float32)
        if toks:
            out[f"{m}:tok"] = np.concatenate(toks)
        if post:
            out[f"{m}:post"] = np.concatenate(post).astype(np.float32)
    return out


def _cached(path: Path, make):
    if path.is_file():
        z = np.load(path)
        return {k: z[k] for k in z.files}
    t0 = time.time()
    out = make()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez(tmp, **out)
    tmp.replace(path)
    print(f"features {path.parent.name}/{path.name}: {time.time() - t0:.0f}s", flush=True)
    return out


class Features:
    """Per (encoder set, seed, catalogue, split) inputs of the methods, cached as .npz."""

    def __init__(self):
        self._tensors = {}
        self._sep = {}

    def tensors(self, cat):
        if cat not in self._tensors:
            self._tensors[cat] = tensors_of(cat)
        return self._tensors[cat]

    def norm(self):
        return self.tensors("train")   # every catalogue is normalised with the training data's statistics

    def sep(self, seed, cat, split):
        def make():
            if seed not in self._sep:
                self._sep[seed] = sep_encoders(seed)
            encs, heads = self._sep[seed]
            return encode_split(encs, heads, self.norm(), self.tensors(cat)[split])
        return _cached(root() / "feats" / f"sep_s{seed}" / f"{cat}_{split}.npz", make)

    def random_audio(self, seed, cat, split):
        """The audio encoder left at its initialisation (VAT-CMR with an image modality dominant)."""
        from .train import seeded_encoder

        def make():
            enc = seeded_encoder("audio", current().ow.preset, seed).eval()
            return encode_split({"audio": enc}, {}, self.norm(), self.tensors(cat)[split], ("audio",))
        return _cached(root() / "feats" / f"randaudio_s{seed}" / f"{cat}_{split}.npz", make)

    def encoder_set(self, name, seed, cat, split):
        f = dict(self.sep(seed, cat, split))
        if name == "image":
            f.update(self.random_audio(seed, cat, split))
        elif name != "audio":
            raise ValueError(name)
        return f

    def joint(self, seed, cat, split):
        """Amendment 14: pooled features of the three joint models of a seed, "<query>/<modality>" for
        the model of each query modality (JointTripletMethod picks each configuration's)."""
        out = {}
        for q in MODALITIES:
            f = _cached(root() / "feats" / f"joint_s{seed}" / f"{q}_{cat}_{split}.npz",
                        lambda: encode_split(joint_encoders(seed, q), {}, self.norm(), self.tensors(cat)[split],
                                             tokens=False))
            out.update({f"{q}/{m}": f[m] for m in MODALITIES})
        return out

    def infonce(self, seed, cat, split, name="infonce"):
        """A joint-space method's embeddings (JOINT_SPACE: its encoders' preset; the inputs are the
        same tensors, as every preset here shares the image size and audio window)."""
        from .infonce import InfoNCEModel, embeddings

        def make():
            ckpt = encoder_run(name, seed) / "infonce.pt"
            if not ckpt.is_file():
                raise SystemExit(f"{ckpt}: the {name} encoders of seed {seed} are not trained (open_world.sh trains them)")
            st = torch.load(ckpt, map_location="cpu", weights_only=False)
            if not st.get("done"):
                raise SystemExit(f"{encoder_run(name, seed)}: not finished")
            model = InfoNCEModel(PRESETS[current().ow.joint_space[name]], seed)
            model.load_state_dict(st["modules"]["model"])
            return embeddings(model, self.norm(), self.tensors(cat)[split])
        return _cached(root() / "feats" / f"{name}_s{seed}" / f"{cat}_{split}.npz", make)

    def cca_raw(self, cat, split):
        from .baselines import raw_features
        return _cached(root() / "feats" / "raw" / f"{cat}_{split}.npz",
                       lambda: raw_features(self.tensors(cat), split))


# ----------------------------------------------------------------- methods
class TripletMethod:
    """VAT-CMR heads, one per bundle; a configuration is embedded by the bundle that serves it."""

    def __init__(self, heads: dict):
        self.by_config = {c: heads[b] for b in heads for c in bundle_configurations(BUNDLE_PAIRS[b])}

    def embed(self, feats, side, config):
        head = self.by_config[config]
        tokens = head.fusion.__class__.__name__ == "TokenAttentionFusion"
        f = {m: feats[f"{m}:tok" if tokens else m] for m in side}
        return embed_split(head, f, side)


class JointTripletMethod(TripletMethod):
    """The joint-loss row (amendment 14): a configuration is embedded by its bundle's head on
    the features of the joint model of that bundle's query modality ("<query>/<modality>")."""

    def embed(self, feats, side, config):
        q = third_modality(self.by_config[config].pair)
        return super().embed({m: feats[f"{q}/{m}"] for m in side}, side, config)


class DSCMRMethod:
    def __init__(self, net):
        self.net = net.eval()

    @torch.no_grad()
    def embed(self, feats, side, config=None):
        return self.net.side(side, {m: torch.from_numpy(np.asarray(feats[m], np.float32)) for m in side}).numpy()


class PosteriorKNN:
    """kNN on cross-entropy features: each modality's class posterior over the training objects."""

    @staticmethod
    def embed(feats, side, config=None):
        return np.mean([feats[f"{m}:post"] for m in side], axis=0)


class CCAMethod:
    """One closed-form CCA per pair of sides of a configuration, fit on the training objects."""

    def __init__(self, fits: dict):
        self.fits = fits

    def embed(self, feats, side, config):
        q, r = parse_config(config)
        key = tuple(sorted([q, r]))
        cca = self.fits[key]
        x = np.concatenate([feats[m] for m in side], axis=1)
        return ((x - cca.mx) @ cca.a if side == key[0] else (x - cca.my) @ cca.b).astype(np.float32)


def _val_view(fe):
    return NovelView(fe.tensors("val"), 5)


def triplet_inputs(fe, setting, seed):
    """inputs(cat, split) -> feats of a VAT-CMR setting: its encoder set, or with the joint loss
    (amendment 14) the three joint models' features."""
    if setting["dominant"] == "joint":
        return lambda cat, split: fe.joint(seed, cat, split)
    return lambda cat, split: fe.encoder_set(setting["dominant"], seed, cat, split)


def train_triplet_method(fe, setting, seed, log):
    """{bundle: BundleHead} for one VAT-CMR setting (fusion, dominant) and seed."""
    d = root() / "heads" / f"triplet_{setting['fusion']}_{setting['dominant']}_s{seed}"
    d.mkdir(parents=True, exist_ok=True)
    joint = setting["dominant"] == "joint"
    kind = JointTripletMethod if joint else TripletMethod
    inputs = triplet_inputs(fe, setting, seed)
    tr = inputs("train", "train")
    val = {s: inputs("val", s) for s in ("train", "test")}
    labels = {"train": fe.tensors("train")["train"].labels}
    view = _val_view(fe)
    heads = {}
    for b, pair in BUNDLE_PAIRS.items():
        # the training features: the bundle's query modality's joint model, or the shared encoder set
        key = (lambda m, q=third_modality(pair): f"{q}/{m}") if joint else \
            (lambda m: f"{m}:tok") if setting["fusion"] == "tokens" else (lambda m: m)
        feats = {"train": {m: tr[key(m)] for m in MODALITIES}}
        hp = d / f"head_{b}.pt"
        head = BundleHead(pair, setting["fusion"])
        if hp.is_file():
            head.load_state_dict(torch.load(hp, weights_only=False)); heads[b] = head.eval(); continue
        t0 = time.time()
        configs = bundle_configurations(pair)
        head, hist, best = train_triplet(
            feats, labels, pair, d / f"triplet_{b}.pt", log, HEAD_EPOCHS, TRIPLET_BATCH, TRIPLET_LR, seed,
            setting["fusion"], anchors_per_epoch=HEAD_ANCHORS,
            val_fn=lambda h: mean_map5(kind({b: h}), val, view, configs))
        torch.save(head.state_dict(), hp)
        write_json(d / f"head_{b}.json", {"best_epoch": best, "history": hist, "seconds": time.time() - t0})
        log(f"{d.name} {b}: best epoch {best}, {time.time() - t0:.0f}s")
        heads[b] = head
    return kind(heads)


def fit_head(net, loss_of, n, method_of, val, view, seed, path, log, info=None):
    """The heads' budget for a head trained by batches of frozen features (DSCMR, the
    attribute heads): HEAD_EPOCHS epochs of HEAD_ANCHORS samples in random batches of
    DSCMR_BATCH, Adam DSCMR_LR; each epoch scored on the validation objects
    (mean_map5 of method_of(net)) and the best one kept, saved to `path` with a
    .json of the history beside it."""
    opt = torch.optim.Adam(net.parameters(), lr=DSCMR_LR)
    rng = np.random.default_rng(seed)
    best, hist, t0 = (-1.0, -1, None), [], time.time()
    for ep in range(HEAD_EPOCHS):
        net.train()
        for _ in range(HEAD_ANCHORS // DSCMR_BATCH):
            loss = loss_of(torch.from_numpy(rng.integers(0, n, DSCMR_BATCH)))
            opt.zero_grad(); loss.backward(); opt.step()
        net.eval()
        _, score = mean_map5(method_of(net), val, view)
        hist.append({"epoch": ep, "val_mean": score})
        if score > best[0]:
            best = (score, ep, {k: v.clone() for k, v in net.state_dict().items()})
    net.load_state_dict(best[2])
    net.eval()
    torch.save(net.state_dict(), path)
    write_json(path.with_suffix(".json"), {"best_epoch": best[1], "history": hist, "seconds": time.time() - t0,
                                           **(info or {})})
    log(f"{path.parent.name}: best epoch {best[1]} val {best[0]:.4f}, {time.time() - t0:.0f}s")


def train_dscmr_method(fe, setting, seed, encoder_set, log):
    """DSCMR on frozen features, the heads' budget, the best validation-object epoch kept."""
    from .baselines import DSCMR
    d = root() / "heads" / f"dscmr_{encoder_set}_lam{setting['lam']}_s{seed}"
    d.mkdir(parents=True, exist_ok=True)
    tr = fe.encoder_set(encoder_set, seed, "train", "train")
    y = torch.from_numpy(fe.tensors("train")["train"].labels)
    torch.manual_seed(seed)   # before the net: its initialisation is part of the seed
    net = DSCMR(classes=int(y.max()) + 1)
    hp = d / "net.pt"
    if hp.is_file():
        net.load_state_dict(torch.load(hp, weights_only=False))
        return DSCMRMethod(net)
    val = {s: fe.encoder_set(encoder_set, seed, "val", s) for s in ("train", "test")}
    view = _val_view(fe)
    x = {m: torch.from_numpy(tr[m]) for m in MODALITIES}

    def loss_of(idx):
        u = {m: net.maps[m](x[m][idx]) for m in MODALITIES}
        loss = sum(F.cross_entropy(net.cls(u[m]), y[idx]) for m in MODALITIES)
        for i, a in enumerate(MODALITIES):
            for b in MODALITIES[i + 1:]:
                loss = loss + setting["lam"] * (u[a] - u[b]).pow(2).sum(1).mean()
        return loss
    fit_head(net, loss_of, len(y), DSCMRMethod, val, view, seed, hp, log)
    return DSCMRMethod(net.eval())


ATTRIBUTES = ("kind", "material", "size", "wall")


def object_attributes(data_dir) -> np.ndarray:
    """[objects, 4] class indices per attribute from a procedural manifest: shape kind,
    material, and the quartile (over this catalogue's objects) of size and of wall thickness."""
    objs = json.loads((Path(data_dir) / "manifest.json").read_text())["objects"]
    kinds = sorted({o["procedural"]["kind"] for o in objs})
    mats = sorted({o["procedural"]["material"] for o in objs})
    size = np.array([o["size_m"] for o in objs]); wall = np.array([o["thickness_m"] for o in objs])
    qs = lambda x: np.searchsorted(np.quantile(x, [0.25, 0.5, 0.75]), x, side="right")
    return np.stack([[kinds.index(o["procedural"]["kind"]) for o in objs],
                     [mats.index(o["procedural"]["material"]) for o in objs], qs(size), qs(wall)], 1)


class AttributeMethod:
    """Per modality, one head over the frozen `sep` feature predicting the training
    objects' physical attributes; a side is the concatenation of the attribute
    posteriors (a fused side: the mean of its two modalities'), compared by
    Euclidean distance. Attributes, unlike object identities, recur in novel objects."""

    def __init__(self, heads, sizes):
        self.heads, self.sizes = heads, sizes

    @torch.no_grad()
    def posterior(self, m, x):
        logits = self.heads[m](torch.from_numpy(np.asarray(x, np.float32)))
        return torch.cat([F.softmax(z, 1) for z in torch.split(logits, self.sizes, 1)], 1).numpy()

    def embed(self, feats, side, config=None):
        return np.mean([self.posterior(m, feats[m]) for m in side], axis=0)


def train_attribute_method(fe, seed, log):
    d = root() / "heads" / f"attributes_s{seed}"
    d.mkdir(parents=True, exist_ok=True)
    attrs = object_attributes(current().ow.data / current().ow.catalogues["train"])
    sizes = [int(attrs[:, j].max()) + 1 for j in range(attrs.shape[1])]
    torch.manual_seed(seed)
    heads = torch.nn.ModuleDict({m: torch.nn.Sequential(torch.nn.Linear(200, 256), torch.nn.ReLU(),
                                                        torch.nn.Linear(256, sum(sizes))) for m in MODALITIES})
    hp = d / "heads.pt"
    if hp.is_file():
        heads.load_state_dict(torch.load(hp, weights_only=False))
        return AttributeMethod(heads.eval(), sizes)
    tr = fe.sep(seed, "train", "train")
    x = {m: torch.from_numpy(tr[m]) for m in MODALITIES}
    y = torch.from_numpy(attrs[fe.tensors("train")["train"].labels])
    val = {s: fe.sep(seed, "val", s) for s in ("train", "test")}
    view = _val_view(fe)

    def loss_of(idx):
        loss = 0.0
        for m in MODALITIES:
            parts = torch.split(heads[m](x[m][idx]), sizes, 1)
            loss = loss + sum(F.cross_entropy(z, y[idx, j]) for j, z in enumerate(parts))
        return loss
    fit_head(heads, loss_of, len(y), lambda h: AttributeMethod(h, sizes), val, view, seed, hp, log,
             {"attributes": list(ATTRIBUTES), "classes": sizes})
    return AttributeMethod(heads.eval(), sizes)


def cca_method(fe, setting):
    from .baselines import ClosedFormCCA, apply_pca, fit_pca
    raw = fe.cca_raw("train", "train")
    pcas = fit_pca(raw)
    fits = {}
    tr = apply_pca(pcas, raw)
    for c in CONFIGURATIONS:
        q, r = parse_config(c)
        key = tuple(sorted([q, r]))
        if key not in fits:
            cca = ClosedFormCCA(n_components=setting["components"])
            cca.fit(np.concatenate([tr[m] for m in key[0]], 1), np.concatenate([tr[m] for m in key[1]], 1))
            fits[key] = cca
    method = CCAMethod(fits)
    method.pcas = pcas
    return method


def cca_inputs(fe, method, cat, split):
    from .baselines import apply_pca
    return apply_pca(method.pcas, fe.cca_raw(cat, split))


def build(fe, name, setting, seed, log):
    """(method, inputs(cat, split) -> feats) for one method, setting and seed."""
    if name in ("vatcmr_tokens", "concat"):
        setting = {**setting, "dominant": shared_encoder_set()}
    if name in ("vatcmr_single", "vatcmr_tokens", "concat", "joint"):
        return train_triplet_method(fe, setting, seed, log), triplet_inputs(fe, setting, seed)
    if name.startswith("objectfolder"):
        es = "audio" if name == "objectfolder_own" else shared_encoder_set()
        return train_dscmr_method(fe, setting, seed, es, log), (lambda cat, split: fe.encoder_set(es, seed, cat, split))
    if name == "knn_ce":
        return PosteriorKNN(), (lambda cat, split: fe.sep(seed, cat, split))
    if name == "attributes":
        return train_attribute_method(fe, seed, log), (lambda cat, split: fe.sep(seed, cat, split))
    if name == "cca":
        m = cca_method(fe, setting)
        return m, (lambda cat, split: cca_inputs(fe, m, cat, split))
    if name in current().ow.joint_space:
        return __import__("vatcmr_train.infonce", fromlist=["JointSpace"]).JointSpace, \
            (lambda cat, split: fe.infonce(seed, cat, split, name))
    raise ValueError(name)


def shared_encoder_set() -> str:
    """The encoder set VAT-CMR (paper-literal) selected: "audio" (the sep set) or "image"."""
    sel = json.loads(selection_path().read_text()) if selection_path().is_file() else {}
    if "vatcmr_single" not in sel.get("chosen", {}):
        raise SystemExit("the VAT-CMR variants and objectfolder_shared need VAT-CMR's dominant modality first "
                         "(heads --seeds 0 --methods vatcmr_single, then select --methods vatcmr_single)")
    return METHODS["vatcmr_single"][sel["chosen"]["vatcmr_single"]]["dominant"]


def val_score(fe, method, inputs):
    feats = {s: inputs("val", s) for s in ("train", "test")}
    return mean_map5(method, feats, _val_view(fe))


# ----------------------------------------------------------------- stages
def stage_select(fe, methods, log):
    """Seed 0: every setting on validation objects; the best is kept per method."""
    sel = json.loads(selection_path().read_text()) if selection_path().is_file() else {"scores": {}, "chosen": {}}
    for name in methods:
        if name in sel["chosen"]:
            continue
        scores = []
        for i, setting in enumerate(METHODS[name]):
            method, inputs = build(fe, name, setting, 0, log)
            per, mean = val_score(fe, method, inputs)
            scores.append({"setting": setting, "val_map_at_5_mean": mean, "val_map_at_5": per})
            log(f"select {name} {setting}: val MAP@5 {mean:.4f}")
        sel["scores"][name] = scores
        sel["chosen"][name] = int(np.argmax([s["val_map_at_5_mean"] for s in scores]))
        write_json(selection_path(), sel)
    return sel


def stage_evaluate(fe, methods, split_group, log, seeds=SEEDS):
    """Per-query results of the chosen setting, every seed. split_group "val": the
    validation objects (K = 5); "test": test objects (nominal K 1/3/5, novel and
    mixed, robot and harsh at K = 5) and new samples of the training objects."""
    sel = json.loads(selection_path().read_text())
    missing = [m for m in methods if m not in sel["chosen"]]
    if missing:
        raise SystemExit(f"not selected on validation objects yet: {missing} (run select first)")
    out = root() / "results"
    for name in methods:
        setting = METHODS[name][sel["chosen"][name]]
        for seed in ((0,) if name in SEED_FREE else seeds):
            if split_group == "test" and not (out / name / f"s{seed}" / "val_k5_novel.npz").is_file():
                raise SystemExit(f"{name} seed {seed}: evaluate it on validation objects first")
            method, inputs = None, None
            jobs = []
            if split_group == "val":
                # new samples of the training objects (no test object): the novel/known ratio's denominator
                jobs += [("val", 5, "novel"), ("train", 5, "reference")]
            else:
                jobs += [("test", k, g) for k in KS for g in ("novel", "mixed")]
                jobs += [("test_robot", 5, "novel"), ("test_harsh", 5, "novel")]
                jobs += [("train", k, "reference") for k in KS if k != 5]
            for cat, k, gallery in jobs:
                p = out / name / f"s{seed}" / f"{cat}_k{k}_{gallery}.npz"
                if p.is_file():
                    continue
                if method is None:
                    method, inputs = build(fe, name, setting, seed, log)
                t0 = time.time()
                if gallery == "reference":
                    view = ReferenceView(fe.tensors("train"), k)
                    res = reference_results(method, inputs("train", "test"), view, k=5)
                else:
                    view = NovelView(fe.tensors(cat), k)
                    feats = {s: inputs(cat, s) for s in ("train", "test")}
                    dist = None
                    if gallery == "mixed":
                        dist = (inputs("train", "test"), ReferenceView(fe.tensors("train"), k))
                    res = novel_results(method, feats, view, k=5, distractors=dist)
                save_results(p, res, view)
                log(f"evaluate {name} s{seed} {cat} K={k} {gallery}: {time.time() - t0:.0f}s")


TSNE_OBJECTS, TSNE_SAMPLES = 12, 30


def stage_tsne(fe, split_group, log):
    """t-SNE of novel objects (the validation objects, or with "test" the test
    objects) in the shipped models' space (ow_report.shipped_choice): the first
    TSNE_SAMPLES queries of each of the first TSNE_OBJECTS objects, each modality
    embedded as a query side; colour is the object, the marker the modality."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.manifold import TSNE
    from .open_world import rank_in_label
    choice = shipped_choice()
    if choice is None:
        raise SystemExit("no method evaluated on validation objects yet (evaluate first)")
    name, seed, _ = choice
    cat = "val" if split_group == "val" else "test"
    if cat == "test" and not (root() / "results" / name / f"s{seed}" / "test_k5_novel.npz").is_file():
        # amendment 12: test objects are embedded for the figure only once the shipped models are scored there
        log(f"tsne {name} s{seed} test: not drawn, the shipped models are not scored on test objects yet")
        return
    sel = json.loads(selection_path().read_text())
    method, inputs = build(fe, name, METHODS[name][sel["chosen"][name]], seed, log)
    labels = fe.tensors(cat)["test"].labels
    rows = np.flatnonzero((labels < TSNE_OBJECTS) & (rank_in_label(labels) < TSNE_SAMPLES))
    feats = inputs(cat, "test")
    pts, objs, mods = [], [], []
    for m in MODALITIES:
        other = next(o for o in MODALITIES if o != m)
        e = method.embed({k: v[rows] for k, v in feats.items()}, (m,), f"{m}->{other}")
        pts.append(e); objs.append(labels[rows]); mods += [m] * len(rows)
    xy = TSNE(n_components=2, perplexity=30, init="pca", random_state=0).fit_transform(np.concatenate(pts))
    objs, mods = np.concatenate(objs), np.array(mods)
    fig, ax = plt.subplots(figsize=(7, 6), dpi=100)
    cmap = plt.get_cmap("tab20")
    for m, marker in zip(MODALITIES, ("o", "s", "^")):
        k = mods == m
        ax.scatter(xy[k, 0], xy[k, 1], c=[cmap(o % 20) for o in objs[k]], marker=marker, s=12, label=m, alpha=0.8)
    ax.legend(fontsize=8)
    ax.set_xticks([]); ax.set_yticks([])
    what = "validation" if cat == "val" else "test"
    ax.set_title(f"{TSNE_OBJECTS} {what} objects (colour), {LABELS[name]}, seed {seed}", fontsize=9)
    fig.tight_layout()
    fig.savefig(tsne_path(cat), metadata={"Software": None})
    plt.close(fig)
    log(f"tsne {name} s{seed} {cat}: {tsne_path(cat)}")


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train ow_bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stage", choices=["features", "heads", "select", "evaluate", "report", "tsne"])
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    p.add_argument("--split", default="val", choices=["val", "test"])
    p.add_argument("--threads", type=int, default=None)
    a = p.parse_args(argv)
    set_threads(a.threads)
    methods = [m for m in a.methods.split(",") if m]
    for m in methods:
        if m not in METHODS:
            raise SystemExit(f"unknown method {m!r}; known: {', '.join(METHODS)}")
    log = Logger(root() / "bench.log")
    fe = Features()
    if a.stage == "heads":
        sel = json.loads(selection_path().read_text()) if selection_path().is_file() else {"chosen": {}}
        for seed in map(int, a.seeds.split(",")):
            for name in methods:
                if name in SEED_FREE and seed != 0:
                    continue
                settings = range(len(METHODS[name])) if seed == 0 else [sel["chosen"].get(name)]
                if None in settings:
                    raise SystemExit(f"{name}: seed {seed} needs the seed-0 selection first")
                for i in settings:
                    build(fe, name, METHODS[name][i], seed, log)
    elif a.stage == "select":
        stage_select(fe, methods, log)
    elif a.stage == "evaluate":
        stage_evaluate(fe, methods, a.split, log, tuple(map(int, a.seeds.split(","))))
    elif a.stage == "report":
        report([])
    elif a.stage == "tsne":
        stage_tsne(fe, a.split, log)
    elif a.stage == "features":
        # the test catalogues only with --split test (amendment 12: they are rendered by `open_world.sh test`)
        cats = [c for c in current().ow.catalogues if a.split == "test" or not c.startswith("test")]
        for seed in map(int, a.seeds.split(",")):
            for cat in cats:
                for split in ("train", "test"):   # a novel catalogue has no val split
                    fe.sep(seed, cat, split)
