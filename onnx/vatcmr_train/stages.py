"""Training stages: cross-entropy (per-modality or joint) and triplet, both resumable.

Cross-entropy stage (`train_ce`): the modules listed are optimised with Adam on
a cross-entropy loss; a checkpoint (modules, optimiser, epoch, position inside
the epoch, history, the best epoch so far) is written at every epoch end and
every `ckpt_s` seconds, and a restarted process continues from it. The stage's
output is the epoch with the best validation accuracy (at lr 1e-3 without decay
the last epoch is not always the best: vision 0.946 then 0.911 in the camera
conditions experiment, results/experiments/camera_conditions); a finished
checkpoint holds it as "modules" and the last epoch as "last", from which a
longer schedule continues.

Triplet stage (`train_triplet`): encoders are frozen; their 200-d features are
cached and the fusion module and the projector are trained with the paper's
triplet loss between the query side and the retrieval sides of one bundle.
Optionally (`encoders=`, beyond the paper: vatcmr_train.finetune) some encoders
are trained through the same loss, their features computed from the images.
"""
from __future__ import annotations

import time

import numpy as np
import torch

from vatcmr.constants import MODALITIES, third_modality
from vatcmr.losses import hardest_negatives, triplet_loss
from vatcmr.metrics import retrieval_map
from vatcmr.model import Projector, make_fusion

from .common import save_atomic


def _load(path):
    if path.is_file():
        return torch.load(path, map_location="cpu", weights_only=False)
    return None


def _snapshot(module):
    return {k: v.clone() for k, v in module.state_dict().items()}


def train_ce(tensors, ckpt_path, modules: dict, mods, loss_fn, epochs, batch, lr, log, seed=0,
             train_idx=None, val_fn=None, ckpt_s=180.0, select_key="val_acc", order_fn=None):
    """Generic resumable cross-entropy loop. loss_fn(modules, inputs, labels) -> loss.
    The epoch kept is the one with the highest val_fn()[select_key]. order_fn(epoch, rows) gives an
    epoch's row order (default: a seeded permutation of the rows)."""
    params = [p for m in modules.values() for p in m.parameters()]
    opt = torch.optim.Adam(params, lr=lr)
    state = _load(ckpt_path)
    epoch, step, history, best = 0, 0, [], None
    if state is not None:
        finished = state.get("done") and state["epoch"] >= epochs
        weights = state["modules"] if finished else state.get("last", state["modules"])
        for k, m in modules.items():
            m.load_state_dict(weights[k])
        if finished:
            return state["history"]
        opt.load_state_dict(state["opt"])
        epoch, step, history, best = state["epoch"], state["step"], state["history"], state.get("best")
        log(f"resume {ckpt_path.name}: epoch {epoch} step {step}")
    tr = tensors["train"]
    idx_all = np.arange(tr.n) if train_idx is None else np.asarray(train_idx)

    def current():  # a snapshot that later steps do not change (torch.save in save() needs none)
        return {k: _snapshot(m) for k, m in modules.items()}

    def save(done=False):
        st = {"modules": {k: m.state_dict() for k, m in modules.items()}, "opt": opt.state_dict(), "epoch": epoch,
              "step": step, "history": history, "done": done, "best": best}
        if done and best is not None:
            st["last"], st["modules"] = st["modules"], best["modules"]
        save_atomic(st, ckpt_path)
    while epoch < epochs:
        perm = (order_fn(epoch, idx_all) if order_fn is not None
                else np.random.default_rng(seed * 100003 + epoch).permutation(idx_all))
        nsteps = (len(perm) + batch - 1) // batch
        for m in modules.values():
            m.train()
        t0, last_ck, tot, cnt = time.time(), time.time(), 0.0, 0
        while step < nsteps:
            bi = perm[step * batch:(step + 1) * batch]
            inp = tensors.batch(tr, bi, mods)
            y = torch.from_numpy(tr.labels[bi])
            loss = loss_fn(modules, inp, y)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            tot += loss.item(); cnt += 1
            step += 1
            if step % 100 == 0:
                log(f"  {ckpt_path.stem} ep {epoch} step {step}/{nsteps} loss {tot / cnt:.4f} "
                    f"({(time.time() - t0) / cnt * 1000:.0f} ms/step)")
            if time.time() - last_ck > ckpt_s:
                save(); last_ck = time.time()
        rec = {"epoch": epoch, "train_loss": tot / max(cnt, 1), "seconds": time.time() - t0,
               "steps": cnt, "batch": batch}
        if val_fn is not None:
            for m in modules.values():
                m.eval()
            rec.update(val_fn(modules))
        history.append(rec)
        log(f"{ckpt_path.stem} epoch {epoch}: {rec}")
        if select_key in rec and (best is None or rec[select_key] > best[select_key]):
            best = {"epoch": epoch, select_key: rec[select_key], "modules": current()}
        epoch, step = epoch + 1, 0
        save(done=epoch >= epochs)
    if best is not None and best["epoch"] != epoch - 1:
        log(f"{ckpt_path.stem}: keeping epoch {best['epoch']} ({select_key} {best[select_key]}) of {epoch}")
        for k, m in modules.items():
            m.load_state_dict(best["modules"][k])
    return history


# ----------------------------------------------------------------- triplet stage
class BundleHead(torch.nn.Module):
    """Fusion + projector of one bundle, with the embedding of any side."""

    def __init__(self, pair, fusion_kind="attention"):
        super().__init__()
        self.pair = tuple(pair)
        self.fusion = make_fusion(fusion_kind)
        self.projector = Projector()

    def embed(self, side, feats):
        """side: tuple of modalities; feats: {modality: tensor [B, 200]}, or for
        token fusion [B, T, 200] token sequences (a single modality is then the
        mean of its tokens, which is exactly its pooled feature)."""
        if len(side) == 1:
            x = feats[side[0]]
            return self.projector(x.mean(1) if x.dim() == 3 else x)
        a, b = side
        return self.projector(self.fusion(feats[a], feats[b]))


def bundle_sides(pair):
    q = (third_modality(pair),)
    x, y = (pair[0],), (pair[1],)
    return q, [tuple(pair), x, y]


@torch.no_grad()
def embed_split(head, feats_split, side, batch=4096):
    head.eval()
    n = len(next(iter(feats_split.values())))
    out = []
    for s in range(0, n, batch):
        f = {m: torch.from_numpy(np.asarray(feats_split[m][s:s + batch], np.float32)) for m in side}
        out.append(head.embed(side, f).numpy())
    return np.concatenate(out)


def evaluate_head(head, feats, labels, configs, query_split="test", gallery_split="train", full=True,
                  max_queries=None):
    """{config: {"map_at_5", "map"}} with query_split queries against the gallery split.
    max_queries: evenly spaced subset of the queries (the validation curve uses 1500)."""
    from vatcmr.constants import parse_config
    res, cache = {}, {}
    if max_queries is not None and len(labels[query_split]) > max_queries:
        sel = np.linspace(0, len(labels[query_split]) - 1, max_queries).astype(int)
        feats = dict(feats)
        labels = dict(labels)
        feats[query_split] = {m: v[sel] for m, v in feats[query_split].items()}
        labels[query_split] = np.asarray(labels[query_split])[sel]
    for c in configs:
        q, r = parse_config(c)
        for side, split in ((q, query_split), (r, gallery_split)):
            if (side, split) not in cache:
                cache[(side, split)] = embed_split(head, feats[split], side)
        m5, mf = retrieval_map(cache[(q, query_split)], labels[query_split],
                               cache[(r, gallery_split)], labels[gallery_split], k=5, full=full)
        res[c] = {"map_at_5": m5, "map": mf}
    return res


def _refresh_features(feats, encoders, tensors, splits=("train", "val")):
    """feats with the features of the fine-tuned encoders recomputed (eval mode)."""
    from .common import extract_features
    out = {s: dict(v) for s, v in feats.items()}
    for m, e in encoders.items():
        for s in splits:
            out[s][m] = extract_features(e, tensors, tensors[s], m)
        _train_mode(e)
    return out


def _train_mode(encoder):
    """Train mode with the batch-norm layers' running statistics frozen (eval mode): the
    fine-tune batches mix anchors, positives and negatives, and a few epochs should
    adjust the CE encoder, not re-estimate its statistics."""
    encoder.train()
    for mod in encoder.modules():
        if isinstance(mod, torch.nn.modules.batchnorm._BatchNorm):
            mod.eval()


def train_triplet(feats, labels, pair, ckpt_path, log, epochs=20, batch=32, lr=1e-4, seed=0,
                  fusion_kind="attention", ckpt_s=180.0, val_configs=None, anchors_per_epoch=None,
                  mining="random", encoders=None, tensors=None, init_head=None, encoder_lr=None, val_fn=None):
    """Train fusion + projector of the bundle `pair` on frozen features.

    feats: {split: {modality: float32 [N, 200]}}; labels: {split: int [N]}.
    Each step takes `batch` anchors; for each retrieval side R of the bundle
    (pair, pair[0], pair[1]) and both directions (query->R, R->query) the
    anchor is the sample's embedding on one side, the positive a random
    same-label sample on the other side, the negative a random other-label
    sample on the other side. mining="batch-hard" replaces the random negative
    by the nearest other-label embedding of the other side among the batch's
    anchors, positives and negatives (the loss itself is the paper's).

    encoders: {modality: module} trained along with the head (same Adam, lr
    encoder_lr or lr, batch-norm statistics frozen); their features come from
    the images of `tensors`, and the validation features are recomputed each
    epoch. init_head: a head state dict to start from; the starting point is
    then validated too and stays the output if no epoch beats it. The best
    epoch's encoder weights are loaded into the modules on return.
    val_fn(head) -> ({config: MAP@5}, score) replaces the closed-set validation
    (the open-world protocol scores validation objects, vatcmr_train.ow_bench).
    Token-fusion features ([N, T, 200], possibly float16) are cast per batch.
    """
    from vatcmr.constants import bundle_configurations
    torch.manual_seed(seed)
    enc = dict(encoders or {})
    if enc and tensors is None:
        raise ValueError("fine-tuning encoders needs the image tensors")
    head = BundleHead(pair, fusion_kind)
    if init_head is not None:
        head.load_state_dict(init_head)
    groups = [{"params": list(head.parameters())}]
    if enc:
        groups.append({"params": [p_ for e in enc.values() for p_ in e.parameters()], "lr": encoder_lr or lr})
    opt = torch.optim.Adam(groups, lr=lr)
    q, rsides = bundle_sides(pair)
    val_configs = val_configs or bundle_configurations(pair)
    state = _load(ckpt_path)
    epoch, history, best = 0, [], None
    if state is not None:
        head.load_state_dict(state["head"]); opt.load_state_dict(state["opt"])
        for m, e in enc.items():
            e.load_state_dict(state["encoders"][m])
        epoch, history, best = state["epoch"], state["history"], state["best"]
        log(f"resume {ckpt_path.name}: epoch {epoch}")
    tr = {m: torch.from_numpy(feats["train"][m]) for m in MODALITIES}
    ytr = np.asarray(labels["train"])
    n = len(ytr)
    order = np.argsort(ytr, kind="stable")
    classes, start, count = np.unique(ytr[order], return_index=True, return_counts=True)
    cls_pos = {int(c): i for i, c in enumerate(classes)}
    ci_of = np.array([cls_pos[int(c)] for c in ytr])
    nc = len(classes)
    need = sorted(set(q) | {m for r in rsides for m in r}, key=MODALITIES.index)

    def validate():
        if val_fn is not None:
            return val_fn(head)
        vfeats = _refresh_features(feats, enc, tensors) if enc else feats
        val = evaluate_head(head, vfeats, labels, val_configs, query_split="val", full=False,
                            max_queries=1500)
        per = {k: v["map_at_5"] for k, v in val.items()}
        return per, float(np.mean(list(per.values())))

    if best is None:
        best = {"score": -1.0, "epoch": -1, "head": None}
        if init_head is not None:  # the starting point competes too: a fine-tune never ships worse on val
            _, best["score"] = validate()
            best["head"], best["encoders"] = _snapshot(head), {m: _snapshot(e) for m, e in enc.items()}
            log(f"{ckpt_path.stem} start: val {best['score']:.4f}")
    while epoch < epochs:
        rng = np.random.default_rng(seed * 7919 + epoch)
        perm = rng.permutation(n)[:anchors_per_epoch or n]
        head.train()
        for e in enc.values():
            _train_mode(e)
        t0, tot, cnt = time.time(), 0.0, 0
        for s in range(0, len(perm), batch):
            ai = perm[s:s + batch]
            ca = ci_of[ai]
            pi = order[start[ca] + (rng.random(len(ai)) * count[ca]).astype(int)]
            cn = (ca + rng.integers(1, nc, len(ai))) % nc
            ni = order[start[cn] + (rng.random(len(ai)) * count[cn]).astype(int)]
            b = len(ai)
            # one projector pass over all sides of anchors, positives and negatives
            rows = np.concatenate([ai, pi, ni])
            f = {m: tr[m][rows].float() for m in need if m not in enc}
            if enc:
                imgs = tensors.batch(tensors["train"], rows, tuple(enc))
                f.update({m: e(imgs[m]) for m, e in enc.items()})
            emb = {side: head.embed(side, f) for side in [q] + rsides}
            loss = 0.0
            yl = torch.from_numpy(ytr[rows])
            for r in rsides:
                eq, er = emb[q], emb[r]
                if mining == "batch-hard":
                    nq = hardest_negatives(er[:b], eq, yl[:b], yl)
                    nr = hardest_negatives(eq[:b], er, yl[:b], yl)
                else:
                    nq, nr = eq[2 * b:], er[2 * b:]
                loss = loss + triplet_loss(er[:b], eq[b:2 * b], nq) + triplet_loss(eq[:b], er[b:2 * b], nr)
            loss = loss / (2 * len(rsides))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            tot += loss.item(); cnt += 1
        val, score = validate()
        rec = {"epoch": epoch, "loss": tot / cnt, "seconds": time.time() - t0,
               "val_map_at_5": val, "val_mean": score}
        history.append(rec)
        log(f"{ckpt_path.stem} epoch {epoch}: loss {rec['loss']:.4f} val {score:.4f} ({rec['seconds']:.0f}s)")
        if score > best["score"]:
            best = {"score": score, "epoch": epoch, "head": _snapshot(head),
                    "encoders": {m: _snapshot(e) for m, e in enc.items()}}
        epoch += 1
        save_atomic({"head": head.state_dict(), "opt": opt.state_dict(), "epoch": epoch,
                     "history": history, "best": best,
                     "encoders": {m: e.state_dict() for m, e in enc.items()}}, ckpt_path)
    if best["head"] is not None:
        head.load_state_dict(best["head"])
        for m, e in enc.items():
            e.load_state_dict(best["encoders"][m])
    head.eval()
    for e in enc.values():
        e.eval()
    return head, history, best["epoch"]
