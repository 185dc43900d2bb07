"""Protocol v2's oracles (onnx/PROTOCOL.md), computed from a catalogue's manifest,
not estimated: exact expectations over the random order inside a cell.

The category oracle knows each object's recorded (kind, material) and nothing
else. For a query of an enrolled object it ranks the K entries of every
enrolled object of the query object's cell first, in random order; a query of
an object whose cell holds no enrolled object is called unknown. The per-sense
category observer does the same on the categories both sides of a
configuration perceive (attributes.perceived_categories). The per-sense observer
with the grade (grade_observer) also reads the grade where both sides perceive it
(touch: not on a smooth relief), exactly: a ceiling of what the senses allow.

With N entries in the cell and R = K of them relevant, the top k <= N ranks
are a uniformly random draw without replacement, so
    E[rel_i * P@i] = R/N * (1 + (i - 1) (R - 1) / (N - 1)) / i
and E[AP@k] = sum_i E[rel_i * P@i] / normaliser, Recall@1 = R / N.
"""
from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from vatcmr.constants import CONFIGURATIONS, parse_config

from .attributes import CATEGORIES, PERCEIVES, load_manifest, object_attributes, perceived_categories
from .open_world import UNKNOWN_OBJECTS


def expected_ap_at_k(n_cell: int, relevant: int, k: int, normaliser: int) -> float:
    """E[AP@k] when the `relevant` entries lie among the first n_cell ranks in random order."""
    if relevant < 1 or n_cell < relevant:
        raise ValueError(f"{relevant} relevant entries in a cell of {n_cell}")
    total = 0.0
    for i in range(1, min(k, n_cell) + 1):
        after = (i - 1) * (relevant - 1) / (n_cell - 1) if n_cell > 1 else 0.0
        total += relevant / n_cell * (1 + after) / i
    return total / normaliser


def query_counts(data_dir, ids) -> dict:
    """{object id: its query samples}: the files of vision/test/<id>, or 1 each where none are rendered."""
    d = Path(data_dir) / "vision" / "test"
    counts = {o: len(list((d / o).glob("*.png"))) if (d / o).is_dir() else 0 for o in ids}
    return counts if all(counts.values()) else {o: 1 for o in ids}


def cell_oracle(attrs: dict, counts: dict, categories, k_enrol: int = 5, k: int = 5,
                unknown_objects: int = UNKNOWN_OBJECTS) -> dict:
    """The oracle on `categories` over one catalogue: its query-weighted MAP@k (both normalisers),
    Recall@1 and unknown-object AUROC. attrs: {id: attributes}; counts: {id: queries}."""
    ids = sorted(attrs)
    unknown = set(ids[len(ids) - unknown_objects:]) if unknown_objects else set()
    enrolled = [o for o in ids if o not in unknown]
    key = {o: tuple(attrs[o][c] for c in CATEGORIES if c in categories) for o in ids}
    cell = Counter(key[o] for o in enrolled)
    gallery = k_enrol * len(enrolled)
    ap_p = ap_r = r1 = w = 0.0
    for o in enrolled:
        n = k_enrol * cell[key[o]]
        q = counts[o]
        ap_p += q * expected_ap_at_k(n, k_enrol, k, min(k, k_enrol))
        ap_r += q * expected_ap_at_k(n, k_enrol, k, min(k, gallery))
        r1 += q * k_enrol / n
        w += q
    # an unknown query is called unknown exactly when its cell is empty; every known query's cell is not
    uq = sum(counts[o] for o in unknown)
    empty = sum(counts[o] for o in unknown if cell[key[o]] == 0)
    auroc = (empty + 0.5 * (uq - empty)) / uq if uq else float("nan")
    return {"map_at_5": ap_p / w, "map_at_5_reference": ap_r / w, "recall_at_1": r1 / w, "auroc": auroc,
            "unknown_called_unknown": empty / uq if uq else float("nan")}


def sees_grade(side, smooth: bool) -> bool:
    """Whether a side (a tuple of senses) perceives an object's grade (attributes.PERCEIVES)."""
    return any(PERCEIVES[m][1] == "always" or not smooth for m in side)


def grade_observer(attrs: dict, counts: dict, categories, q_side, g_side, k_enrol: int = 5, k: int = 5,
                   unknown_objects: int = UNKNOWN_OBJECTS) -> dict:
    """The per-sense observer that also reads the grade: it ranks the enrolled objects of the query
    object's cell (on `categories`) first and, where both sides perceive the query object's grade, by
    the grade's distance, so the query object leads (with any object of exactly its grade, in random
    order); elsewhere the cell in random order. Exact perception: a ceiling, not an estimate.
    Query-weighted MAP@k (both normalisers) and Recall@1."""
    ids = sorted(attrs)
    enrolled = ids[:len(ids) - unknown_objects] if unknown_objects else ids
    key = {o: tuple(attrs[o][c] for c in CATEGORIES if c in categories) for o in ids}
    cell = Counter(key[o] for o in enrolled)
    twin = Counter((key[o], attrs[o]["grade"]) for o in enrolled)
    gallery = k_enrol * len(enrolled)
    ap_p = ap_r = r1 = w = 0.0
    for o in enrolled:
        smooth = attrs[o]["smooth"]
        graded = sees_grade(q_side, smooth) and sees_grade(g_side, smooth)
        n = k_enrol * (twin[(key[o], attrs[o]["grade"])] if graded else cell[key[o]])
        q = counts[o]
        ap_p += q * expected_ap_at_k(n, k_enrol, k, min(k, k_enrol))
        ap_r += q * expected_ap_at_k(n, k_enrol, k, min(k, gallery))
        r1 += q * k_enrol / n
        w += q
    return {"map_at_5": ap_p / w, "map_at_5_reference": ap_r / w, "recall_at_1": r1 / w}


def oracles(data_dir, k_enrol: int = 5) -> dict:
    """{"category": cell_oracle on (kind, material), "per_sense": {configuration: cell_oracle on the
    categories both sides perceive}, "per_sense_mean": the mean over configurations}."""
    attrs = object_attributes(load_manifest(data_dir))
    counts = query_counts(data_dir, attrs)
    out = {"category": cell_oracle(attrs, counts, set(CATEGORIES), k_enrol), "per_sense": {}}
    for c in CONFIGURATIONS:
        qs, rs = parse_config(c)
        shared = perceived_categories(qs) & perceived_categories(rs)
        out["per_sense"][c] = dict(cell_oracle(attrs, counts, shared, k_enrol), categories=sorted(shared))
        out.setdefault("per_sense_grade", {})[c] = grade_observer(attrs, counts, shared, qs, rs, k_enrol)
    per = list(out["per_sense"].values())
    out["per_sense_mean"] = {m: float(np.mean([p[m] for p in per]))
                             for m in ("map_at_5", "map_at_5_reference", "recall_at_1", "auroc")}
    out["per_sense_grade_mean"] = {m: float(np.mean([p[m] for p in out["per_sense_grade"].values()]))
                                   for m in ("map_at_5", "map_at_5_reference", "recall_at_1")}
    return out
