"""The label-free baseline of the open-world protocol (amendment 2): CLIP /
ImageBind-style InfoNCE over the paired samples, all three modalities in one
space.

Fresh vision, touch and audio encoders (the robot preset's, as every method
uses), each followed by a linear map to 200-d and L2 normalisation; the loss is
the symmetric InfoNCE over the three modality pairs of each batch (the other
samples of the batch are the negatives; no object labels are used), with a
learned temperature starting at 0.07. A fused side is the normalised mean of
its two embeddings. Epochs are kept by the protocol's validation score: mean
MAP@5 over the twelve configurations on the validation objects (K = 5).

    python -m vatcmr_train infonce --data TRAIN --select-on VAL --run ow_infonce_seed0 --seed 0
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from vatcmr.constants import FEATURE_DIM, MODALITIES, PRESETS

from .common import Logger, run_dir, set_threads, write_json
from .open_world import NovelView, mean_map5
from .stages import train_ce
from .tensors import load_tensors
from .train import seeded_encoder

PAIRS = [(a, b) for i, a in enumerate(MODALITIES) for b in MODALITIES[i + 1:]]


class InfoNCEModel(nn.Module):
    def __init__(self, preset, seed: int, temperature: float = 0.07):
        super().__init__()
        self.enc = nn.ModuleDict({m: seeded_encoder(m, preset, seed) for m in MODALITIES})
        torch.manual_seed(seed)
        self.proj = nn.ModuleDict({m: nn.Linear(FEATURE_DIM, FEATURE_DIM) for m in MODALITIES})
        self.logit_scale = nn.Parameter(torch.tensor(math.log(1.0 / temperature)))

    def embed(self, m, x):
        return F.normalize(self.proj[m](self.enc[m](x)), dim=1)

    def loss(self, inp, labels=None, heads=None, weight=0.0, attr_labels=None):
        """Symmetric InfoNCE over the three modality pairs; with `labels` (amendment 15) every
        batch sample of the anchor's object is a positive (supervised_contrastive); with `heads`
        (protocol v2's supcon_attr) plus `weight` x the attribute heads' loss on `attr_labels`."""
        z = {m: self.embed(m, inp[m]) for m in MODALITIES}
        extra = weight * heads.loss(z, attr_labels) if heads is not None else 0.0
        scale = self.logit_scale.exp().clamp(max=100.0)
        target = torch.arange(len(z[MODALITIES[0]]))
        total = 0.0
        for a, b in PAIRS:
            logits = scale * z[a] @ z[b].T
            if labels is None:
                total = total + (F.cross_entropy(logits, target) + F.cross_entropy(logits.T, target)) / 2
            else:
                total = total + (supervised_contrastive(logits, labels) + supervised_contrastive(logits.T, labels)) / 2
        return total / len(PAIRS) + extra


class AttributeHeads(nn.Module):
    """Protocol v2's `supcon_attr` heads: one linear map per attribute on the one space, shared by
    the senses, each sense asked only what it perceives (attributes.PERCEIVES). Trained, never exported."""

    def __init__(self, targets, seed: int):
        super().__init__()
        from .attributes import KINDS, MATERIALS
        torch.manual_seed(seed + 7)
        self.targets = targets
        self.kind = nn.Linear(FEATURE_DIM, len(KINDS))
        self.material = nn.Linear(FEATURE_DIM, len(MATERIALS))
        self.grade = nn.Linear(FEATURE_DIM, 1)

    def loss(self, z: dict, labels):
        """The mean over senses and asked attributes of cross-entropy (kind, material) and squared error (grade)."""
        lab = labels.numpy()
        y = {"kind": torch.from_numpy(self.targets.kind[lab]), "material": torch.from_numpy(self.targets.material[lab]),
             "grade": torch.from_numpy(self.targets.grade[lab])}
        terms = []
        for m, zm in z.items():
            for name, mask in self.targets.masks(m, lab).items():
                if not mask.any():
                    continue
                sel = torch.from_numpy(mask)
                out = getattr(self, name)(zm[sel])
                if name == "grade":
                    terms.append(F.mse_loss(out[:, 0], y[name][sel]))
                else:
                    terms.append(F.cross_entropy(out, y[name][sel]))
        return torch.stack(terms).mean()


class AgreementEncoder(nn.Module):
    """Amendment 2 to v2's `supcon_attr_bal_agree`: one sense's embedding z followed by its
    heads' kind and material predictions, v = normalise([z, sqrt(lam) c sqrt(p_kind), sqrt(lam)
    sqrt(p_material)]) with c = 0 for a sense that does not perceive the kind (touch). The cosine of
    two such vectors ranks a single-sense gallery as z.z' + lam x the Bhattacharyya agreement of the
    categories both sides perceive. What the exported encoder outputs (217-d); reads no label."""

    def __init__(self, model, heads, sense: str, lam: float):
        super().__init__()
        from .attributes import PERCEIVES
        self.model, self.heads, self.sense = model, heads, sense
        self.kind_scale = math.sqrt(lam) if "kind" in PERCEIVES[sense][0] else 0.0
        self.material_scale = math.sqrt(lam)

    def forward(self, x):
        return self.of_embedding(self.model.embed(self.sense, x))

    def of_embedding(self, z):
        v = torch.cat([z, self.kind_scale * torch.softmax(self.heads.kind(z), dim=1).sqrt(),
                       self.material_scale * torch.softmax(self.heads.material(z), dim=1).sqrt()], dim=1)
        return v / torch.sqrt(torch.clamp((v * v).sum(dim=1, keepdim=True), min=1e-24))


def supervised_contrastive(logits, labels):
    """SupCon's L_out across modalities: row i's positives are the columns with label i's
    label (its own pair, the diagonal, included); the mean over anchors of the mean negative
    log-softmax over their positives. Equals cross_entropy(logits, arange) when labels are distinct."""
    pos = (labels[:, None] == labels[None, :]).to(logits.dtype)
    logp = F.log_softmax(logits, dim=1)
    return -((logp * pos).sum(1) / pos.sum(1)).mean()


class JointSpace:
    """A method whose per-modality inputs already live in one space: a fused side
    is the normalised mean of its two embeddings."""

    @staticmethod
    def embed(feats, side, config=None):
        if len(side) == 1:
            return feats[side[0]]
        x = (feats[side[0]] + feats[side[1]]) / 2
        return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)


@torch.no_grad()
def embeddings(model, norm_tensors, split_t, batch=250):
    """{modality: [N, 200]} of one split (inputs normalised with the training data's statistics)."""
    model.eval()
    out = {m: [] for m in MODALITIES}
    for s in range(0, split_t.n, batch):
        inp = norm_tensors.batch(split_t, np.arange(s, min(s + batch, split_t.n)))
        for m in MODALITIES:
            out[m].append(model.embed(m, inp[m]).numpy())
    return {m: np.concatenate(v).astype(np.float32) for m, v in out.items()}


def make_val_fn(tensors, novel):
    view = NovelView(novel, 5)

    def val_fn(modules):
        model = modules["model"]
        feats = {s: embeddings(model, tensors, novel[s]) for s in ("train", "test")}
        per, mean = mean_map5(JointSpace, feats, view)
        return {"val_objects_map5": mean, "val_objects_per_config": per}
    return val_fn


def balanced_fn(tensors, a):
    """The epoch order of --balanced (attributes.balanced_order), or None for train_ce's permutation."""
    if not a.balanced:
        return None
    if a.batch % a.balanced:
        raise SystemExit(f"--balanced {a.balanced} does not divide --batch {a.batch}")
    from .attributes import balanced_order
    labels = tensors["train"].labels

    def order(epoch, rows):
        return rows[balanced_order(labels[rows], a.batch // a.balanced, a.balanced, a.seed * 100003 + epoch)]
    return order


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train infonce", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--select-on", required=True, help="validation-object catalogue (epoch selection)")
    p.add_argument("--run", required=True)
    p.add_argument("--preset", default="robot", choices=sorted(PRESETS))
    p.add_argument("--epochs", type=int, default=5)
    p.add_argument("--batch", type=int, default=128)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--supervised", action="store_true",
                   help="amendment 15: the training objects' labels make positives (supervised_contrastive)")
    p.add_argument("--attributes", type=float, default=0.0, metavar="WEIGHT",
                   help="protocol v2's supcon_attr: attribute heads on the training objects' recorded kind, "
                        "material and grade, their loss x WEIGHT (0: none)")
    p.add_argument("--balanced", type=int, default=0, metavar="PER_OBJECT",
                   help="protocol v2's supcon_attr_bal: batches of batch/PER_OBJECT objects x PER_OBJECT samples (0: random)")
    p.add_argument("--max-steps", type=int, default=None, help="steps per epoch cap (smoke tests)")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args(argv)
    set_threads(a.threads)
    preset = PRESETS[a.preset]
    rd = run_dir(a.run)
    log = Logger(rd / "train.log")
    log("args", vars(a))
    write_json(rd / "args.json", vars(a))
    t0 = time.time()
    tensors = load_tensors(a.data, preset, a.workers, log)
    novel = load_tensors(a.select_on, preset, a.workers, log)
    model = InfoNCEModel(preset, a.seed)
    modules = {"model": model}
    if a.attributes:
        from .attributes import Targets, load_manifest
        modules["heads"] = AttributeHeads(Targets(load_manifest(a.data), tensors.meta["objects"]), a.seed)
    idx = None
    if a.max_steps:
        idx = np.random.default_rng(a.seed).permutation(tensors["train"].n)[:a.max_steps * a.batch]
    hist = train_ce(tensors, rd / "infonce.pt", modules, MODALITIES,
                    lambda mo, inp, y: mo["model"].loss(inp, y if a.supervised else None, mo.get("heads"),
                                                     a.attributes, attr_labels=y),
                    a.epochs, a.batch, a.lr, log, a.seed, idx, make_val_fn(tensors, novel),
                    select_key="val_objects_map5", order_fn=balanced_fn(tensors, a))
    write_json(rd / "result.json", {"args": vars(a), "history": hist, "seconds": time.time() - t0,
                                    "temperature": float(1.0 / model.logit_scale.detach().exp())})
    log("done")
