"""What each sense perceives of an object, and the training objects' recorded
attributes as targets (protocol v2's `supcon_attr`, onnx/PROTOCOL.md).

An attribute is a recorded latent parameter of a procedural object
(`objects[i].procedural` in the manifest): its shape kind, its material, and
under the graded rules its grade g in [0, 1], which the generator sets as the
relief angle / pi (src/dataset/procedural.rs, `graded`). Which renderer depends
on which is written in docs/dataset.md ("What each sense perceives"):

- vision: kind (silhouette), material (colour range, finish, transparency) and
  grade (colour, proportion);
- audio: kind (mode family), material (constants) and grade (constants, size);
- touch: material (micro-texture, relief kind) and, only where the relief is not
  smooth, the grade (relief depth, pitch and angle); not the kind.

These labels exist only for training objects; nothing at query time reads them.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

KINDS = ("cup", "mug", "pot", "can", "bowl", "plate", "pan", "bottle", "vase", "box")
MATERIALS = ("ceramic", "glass", "wood", "plastic", "iron", "polycarbonate", "steel")
CATEGORIES = ("kind", "material")
# sense -> the categorical attributes it perceives, and whether it perceives the grade
PERCEIVES = {"vision": ({"kind", "material"}, "always"),
             "audio": ({"kind", "material"}, "always"),
             "touch": ({"material"}, "unless_smooth")}


def perceived_categories(side) -> set:
    """The categorical attributes a side (a tuple of senses) perceives: the union of its senses'."""
    out = set()
    for m in side:
        out |= PERCEIVES[m][0]
    return out


def object_attributes(manifest: dict) -> dict:
    """{object id: {"kind", "material", "grade", "smooth"}} from a procedural manifest."""
    out = {}
    for o in manifest["objects"]:
        p = o.get("procedural")
        if p is None:
            raise ValueError(f"object {o['id']}: not procedural, no recorded attributes")
        relief = p["relief"]
        out[o["id"]] = {"kind": p["kind"], "material": p["material"],
                        "grade": float(relief["angle_rad"]) / math.pi, "smooth": relief["kind"] == "smooth"}
    return out


def load_manifest(data_dir) -> dict:
    return json.loads((Path(data_dir) / "manifest.json").read_text())


class Targets:
    """Per-label attribute arrays of a training catalogue (labels as the tensor cache assigns them)."""

    def __init__(self, manifest: dict, label_of: dict):
        attrs = object_attributes(manifest)
        n = max(label_of.values()) + 1
        self.kind = np.full(n, -1, np.int64)
        self.material = np.full(n, -1, np.int64)
        self.grade = np.zeros(n, np.float32)
        self.smooth = np.zeros(n, bool)
        for oid, label in label_of.items():
            a = attrs[oid]
            self.kind[label] = KINDS.index(a["kind"])
            self.material[label] = MATERIALS.index(a["material"])
            self.grade[label] = a["grade"]
            self.smooth[label] = a["smooth"]
        if (self.kind < 0).any():
            raise ValueError("a label of the tensor cache has no object in the manifest")

    def masks(self, sense: str, labels: np.ndarray) -> dict:
        """{attribute: bool [B]} of what `sense` is asked for on these labels."""
        cats, grade = PERCEIVES[sense]
        b = len(labels)
        out = {c: np.full(b, c in cats) for c in CATEGORIES}
        out["grade"] = np.ones(b, bool) if grade == "always" else ~self.smooth[labels]
        return out


def balanced_order(labels: np.ndarray, objects_per_batch: int, per_object: int, seed: int) -> np.ndarray:
    """A permutation of every row in which each run of objects_per_batch x per_object rows holds
    per_object rows of each of objects_per_batch objects (while enough objects have rows left;
    the remainder follows in random order). Every row appears once."""
    rng = np.random.default_rng(seed)
    pools = {int(l): list(rng.permutation(np.flatnonzero(labels == l))) for l in np.unique(labels)}
    order = []
    while True:
        live = [l for l, p in pools.items() if len(p) >= per_object]
        if len(live) < objects_per_batch:
            break
        for l in rng.choice(live, objects_per_batch, replace=False):
            order.extend(pools[int(l)][:per_object])
            del pools[int(l)][:per_object]
    rest = [i for p in pools.values() for i in p]
    order.extend(rng.permutation(rest).tolist() if rest else [])
    return np.asarray(order, np.int64)
