"""onnx/results/open_world.{json,md} and its figures, from the per-query results
that `ow_bench evaluate` saved (nothing is trained or embedded here, so the
same results give the same files byte for byte). `--from-json` writes the .md
(and the conditions figure) again from the report's committed JSON alone, through
the same markdown(): the JSON holds every number of the .md, and saved_report()
restores the key order that its sorted keys lost (onnx/render_tables.sh checks it).

Headline numbers are seed-means of per-query values; intervals are the
protocol's bootstrap clustered by object (2,000 resamples of the test objects,
the same draws for every method, configuration and seed, so that differences
are paired); AUROC intervals use the same object draws, known and unknown
objects resampled separately.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from vatcmr.constants import CONFIGURATIONS

from .config import LABELS, METHODS, SEED_FREE, SEEDS, current, root, selection_path
from .open_world import KS, load_results
from .protocol import LEVEL, N_RESAMPLES, clustered_mean, paired_difference

RESULTS = Path(__file__).resolve().parents[1] / "results"
SHORT = {"vision": "V", "touch": "T", "audio": "A"}
# the amendments that govern each tag's catalogues (onnx/PROTOCOL.md)
AMENDMENTS = {"g100": "1-5", "gs150": "1-6", "gs300": "1-6", "gt150": "1-7", "gt300": "1-7",
              "gc150": "1-15", "gd150": "1-11"}   # any other: 1-4


def stem() -> str:
    """The report's file stem: amendment 4's catalogues report as open_world.*, any other
    catalogue (VAT_CMR_OW_TAG) beside them."""
    ow = current().ow
    return ("open_world" if ow.tag == "c100" else f"open_world_{ow.tag or 'v100'}") + ow.preset_suffix


def short(c):
    q, r = c.split("->")
    f = lambda s: "".join(SHORT[m] for m in s.split("+"))
    return f"{f(q)}->{f(r)}"


def _seeds(name):
    return (0,) if name in SEED_FREE else SEEDS


def evaluated_seeds(name):
    """The seeds of a method with validation results (a row may have fewer than 3; it says so)."""
    return [s for s in _seeds(name) if (root() / "results" / name / f"s{s}" / "val_k5_novel.npz").is_file()]


def load(name, job):
    """[(per-config results, extra) per evaluated seed] of one evaluation job, or None
    unless every evaluated seed has it."""
    out = []
    for s in evaluated_seeds(name):
        p = root() / "results" / name / f"s{s}" / f"{job}.npz"
        if not p.is_file():
            return None
        out.append(load_results(p))
    return out or None


def load_seed(name, job, seed):
    """[(per-config results, extra)] of one seed's evaluation job, or None."""
    p = root() / "results" / name / f"s{seed}" / f"{job}.npz"
    return [load_results(p)] if p.is_file() else None


# amendment 13: a method's runtime variant (faster encoders in tract) ships in its place when their
# paired validation interval includes 0 or lies above it
RUNTIME_VARIANTS = {"infonce": "infonce_patch3"}


def shipped_method(val_mean):
    """(shipped method, the runtime rule's record or None) from {method: seed-mean validation
    score}: the best (amendment 12), or its runtime variant once every seed of the variant is
    evaluated and the paired difference variant minus best is not below 0 (amendment 13)."""
    best = max(val_mean, key=val_mean.get)
    var = RUNTIME_VARIANTS.get(best)
    if var not in val_mean or evaluated_seeds(var) != list(_seeds(var)):
        return best, None
    a, objs = seed_mean_values(load(var, "val_k5_novel"))
    d = paired_difference(a, seed_mean_values(load(best, "val_k5_novel"))[0], objs)
    ships = d["hi"] >= 0
    return (var if ships else best), {"variant": var, "of": best, "variant_minus_of": d, "variant_ships": ships}


def shipped_choice():
    """(method, seed, {seed: validation score}): the shipped method (shipped_method) and its
    best seed (amendment 12), or None before any method is evaluated."""
    sel = json.loads(selection_path().read_text())
    val = {n: load(n, "val_k5_novel") for n in METHODS if n in sel["chosen"]}
    val = {n: float(seed_mean_values(v)[0].mean()) for n, v in val.items() if v is not None}
    if not val:
        return None
    shipped, _ = shipped_method(val)
    return (shipped, *best_seed(shipped))


def own_parent(name):
    """The method a runtime variant was derived from (amendment 13), or None."""
    return next((m for m, v in RUNTIME_VARIANTS.items() if v == name), None)


def best_seed(name):
    """(seed, {seed: validation score}): a method's seed with the best validation score."""
    by_seed = {s: float(seed_mean_values(load_seed(name, "val_k5_novel", s))[0].mean()) for s in evaluated_seeds(name)}
    return max(by_seed, key=by_seed.get), by_seed


# the unknown-object scores, in the order the report lists them
REJECTION_SCORES = ("nearest", "margin")


def rejection_choice(name, seed):
    """(score, {score: validation AUROC}): the unknown-object score with the higher
    validation AUROC for one method and seed, "nearest" (distance) or "margin"."""
    val_open = {sc: open_set(load_seed(name, "val_k5_novel", seed), sc)["auroc"]["value"] for sc in REJECTION_SCORES}
    return max(val_open, key=val_open.get), val_open


def shipped_models(rep, shipped):
    """Amendment 12: the shipped models are the shipped method's seed with the best
    validation score, and its rejection score (nearest distance or margin) is the
    one with the higher validation AUROC; the test targets are measured on them."""
    seed, val_seed = best_seed(shipped)
    score, val_open = rejection_choice(shipped, seed)
    out = {"method": shipped, "seed": seed, "val_map_at_5_by_seed": val_seed,
           "rejection_score": score, "val_auroc_by_score": val_open}
    t, r = load_seed(shipped, "test_k5_novel", seed), load_seed(shipped, "train_k5_reference", seed)
    if t is None or r is None:
        return out
    nov, ref = per_config(t), per_config(r)
    ratio = {c: nov[c]["value"] / max(ref[c]["value"], 1e-12) for c in CONFIGURATIONS}
    a, objs = seed_mean_values(t)
    vs, parent = {}, {}
    for name, e in rep["methods"].items():
        if name != shipped and "test" in e:
            d = paired_difference(a, seed_mean_values(load(name, "test_k5_novel"))[0], objs)
            # amendment 13: a runtime variant is compared with its own parent beside the target, not in it
            (parent if name == own_parent(shipped) else vs)[name] = d
    auroc = open_set(t, score)["auroc"]
    out["test"] = {
        "novel_over_reference": ratio, "novel_per_config": nov, "reference_per_config": ref,
        "map_at_5_mean": clustered_mean(a, objs), "auroc": auroc, "vs_seed_mean_of": vs, "vs_own_parent": parent,
        "targets": {"novel_over_reference_at_least_0.85_on_every_configuration": min(ratio.values()) >= 0.85,
                    "mean_auroc_at_least_0.9": auroc["value"] >= 0.9,
                    "above_every_other_method": bool(vs) and all(d["lo"] > 0 for d in vs.values())}}
    return out


def _known(extra):
    return ~extra["unknown"] if "unknown" in extra else np.ones(len(extra["query_labels"]), bool)


def seed_mean_values(runs, field="ap_k", configs=CONFIGURATIONS):
    """(per-query values [Nq] averaged over configs and seeds, query objects), known queries only."""
    res0, extra0 = runs[0]
    known = _known(extra0)
    v = np.mean([[r[c][field][known] for c in configs] for r, _ in runs], axis=(0, 1))
    return v, extra0["query_labels"][known]


def per_config(runs, field="ap_k"):
    out = {}
    res0, extra0 = runs[0]
    known = _known(extra0)
    objs = extra0["query_labels"][known]
    for c in CONFIGURATIONS:
        v = np.mean([r[c][field][known] for r, _ in runs], axis=0)
        out[c] = clustered_mean(v, objs)
    return out


def _auroc_resampled(known, unknown, kobj, uobj, draws_k, draws_u):
    """AUROC of (known, unknown) scores (higher = known) under each object resample: [R+1], the point first."""
    ku, kinv = np.unique(kobj, return_inverse=True)
    uu, uinv = np.unique(uobj, return_inverse=True)
    order = np.argsort(unknown, kind="stable")
    us = unknown[order]
    lo = np.searchsorted(us, known, side="left")
    hi = np.searchsorted(us, known, side="right")
    R = len(draws_k)
    wk = np.zeros((R + 1, len(ku))); wu = np.zeros((R + 1, len(uu)))
    wk[0] = 1; wu[0] = 1
    np.add.at(wk, (np.repeat(np.arange(1, R + 1), draws_k.shape[1]), draws_k.ravel()), 1.0)
    np.add.at(wu, (np.repeat(np.arange(1, R + 1), draws_u.shape[1]), draws_u.ravel()), 1.0)
    W = wk[:, kinv]                              # [R+1, nk]
    V = wu[:, uinv][:, order]                    # [R+1, nu] in sorted order
    cum = np.concatenate([np.zeros((R + 1, 1)), np.cumsum(V, 1)], 1)
    below = cum[:, lo]                           # weight of unknown scores strictly below each known
    ties = cum[:, hi] - cum[:, lo]
    num = (W * (below + 0.5 * ties)).sum(1)
    return num / (W.sum(1) * V.sum(1))


def open_set(runs, score="nearest"):
    """Mean over configurations and seeds of AUROC and FPR at 95% TPR, with a clustered AUROC interval."""
    from vatcmr.metrics import fpr_at_95_tpr
    res0, extra0 = runs[0]
    unk = extra0["unknown"]
    kobj, uobj = extra0["query_labels"][~unk], extra0["query_labels"][unk]
    rng = np.random.default_rng(0)
    nk, nu = len(np.unique(kobj)), len(np.unique(uobj))
    dk = rng.integers(0, nk, (N_RESAMPLES, nk)); du = rng.integers(0, nu, (N_RESAMPLES, nu))
    sign = -1.0 if score == "nearest" else 1.0
    aur, fpr, per = [], [], {}
    for c in CONFIGURATIONS:
        a_c, f_c = [], []
        for r, _ in runs:
            s = sign * r[c][score]
            a = _auroc_resampled(s[~unk], s[unk], kobj, uobj, dk, du)
            a_c.append(a); f_c.append(fpr_at_95_tpr(s[~unk], s[unk]))
        per[c] = {"auroc": float(np.mean([a[0] for a in a_c])), "fpr_at_95_tpr": float(np.mean(f_c))}
        aur.append(np.mean(a_c, 0)); fpr.append(np.mean(f_c))
    m = np.mean(aur, 0)
    lo, hi = np.quantile(m[1:], [(1 - LEVEL) / 2, (1 + LEVEL) / 2])
    return {"auroc": {"value": float(m[0]), "lo": float(lo), "hi": float(hi)},
            "fpr_at_95_tpr": float(np.mean(fpr)), "per_config": per}


def open_set_table(ms, names, split):
    """Markdown rows of the unknown-object table for `split` ("val" or "test")."""
    rows = ["| method | AUROC, nearest distance | FPR@95%TPR, nearest | AUROC, margin | FPR@95%TPR, margin |",
            "|---|---|---|---|---|"]
    for n in names:
        o = ms[n][split]["open_set"]
        rows.append(f"| {ms[n]['label']} | {fmt(o['nearest']['auroc'])} | {o['nearest']['fpr_at_95_tpr']:.3f} | "
                    f"{fmt(o['margin']['auroc'])} | {o['margin']['fpr_at_95_tpr']:.3f} |")
    return rows


def difference_table(diffs, label_of, head):
    """Markdown rows of paired differences ({name: paired_difference})."""
    rows = [f"| {head} | difference [95% CI] | counts (CI excludes 0) |", "|---|---|---|"]
    for n, d in diffs.items():
        rows.append(f"| {label_of(n)} | {d['value']:+.3f} [{d['lo']:+.3f}, {d['hi']:+.3f}] | "
                    f"{'yes' if d['excludes_zero'] else 'no'} |")
    return rows


# the loss pairs, a minus b: amendment 14 (dominant vs joint loss), amendment 15 (supervised vs label-free contrast)
LOSS_PAIRS = (("joint", "vatcmr_single"), ("supcon_patch3", "infonce_patch3"))
# the fusion pairs, a minus b (amendment 3)
FUSION_PAIRS = (("vatcmr_tokens", "vatcmr_single"), ("vatcmr_single", "concat"), ("vatcmr_tokens", "concat"))


def loss_pair_lines(rep, split, ms):
    """Amendments 14-15's read-out: each loss pair's paired difference, with the seeds behind it."""
    pairs = rep.get("loss_pairs", {}).get(split)
    if not pairs:
        return []
    names = list(dict.fromkeys(n for k in pairs for n in k.split(" - ")))
    seeds = "; ".join(f"{n} {', '.join(map(str, ms[n]['seeds']))}" for n in names)
    where = "validation objects" if split == "val" else "test objects, K = 5, nominal"
    return ["", f"Loss pairs (amendment 14: dominant vs joint loss; amendment 15: supervised vs label-free "
                f"contrast), {where}, mean over configurations, paired and clustered by object; seeds: {seeds}:", ""] \
        + difference_table(pairs, lambda k: k, "loss pair") + ([""] if split == "test" else [])


def fmt(iv, d=3):
    return f"{iv['value']:.{d}f} [{iv['lo']:.{d}f}, {iv['hi']:.{d}f}]"


def _test_record(name, t):
    """A method's record on test objects: `t`, its test_k5_novel results, and its other test jobs."""
    out = {"k5": {"per_config": per_config(t)}}
    for k in KS:
        tk = load(name, f"test_k{k}_novel")
        mk = load(name, f"test_k{k}_mixed")
        rk = load(name, f"train_k{k}_reference")
        row = {}
        for field, key in (("ap_k", "map_at_5"), ("ap_k_ref", "map_at_5_ref"), ("hit_1", "recall_at_1"),
                           ("ap", "map")):
            if tk is not None:
                row[key] = clustered_mean(*seed_mean_values(tk, field))
        if mk is not None:
            row["mixed_map_at_5"] = clustered_mean(*seed_mean_values(mk))
        if rk is not None:
            row["reference_map_at_5"] = clustered_mean(*seed_mean_values(rk))
        out.setdefault(f"k{k}", {}).update(row)
    out["open_set"] = {s: open_set(t, s) for s in REJECTION_SCORES}
    r5 = load(name, "train_k5_reference")
    if r5 is not None:
        ref = per_config(r5)
        out["novel_over_reference"] = {
            c: out["k5"]["per_config"][c]["value"] / max(ref[c]["value"], 1e-12) for c in CONFIGURATIONS}
        out["reference_per_config"] = ref
    out["conditions"] = {}
    for cond, job in (("nominal", "test_k5_novel"), ("robot", "test_robot_k5_novel"),
                      ("harsh", "test_harsh_k5_novel")):
        cj = load(name, job)
        if cj is not None:
            out["conditions"][cond] = clustered_mean(*seed_mean_values(cj))
    return out


def build_report():
    """The report (the .json), from the per-query results `ow_bench evaluate` saved under the benchmark's root."""
    sel = json.loads(selection_path().read_text())
    methods = [m for m in METHODS if m in sel["chosen"]]
    rep = {"protocol": f"onnx/PROTOCOL.md, the open-world protocol with amendments {AMENDMENTS.get(current().ow.tag, '1-4')}",
           "interval": f"{int(LEVEL * 100)}% percentile, bootstrap clustered by object, {N_RESAMPLES} resamples",
           "selection": sel, "methods": {}}
    val_mean = {}
    for name in methods:
        e = {"label": LABELS[name], "setting": METHODS[name][sel["chosen"][name]], "seeds": evaluated_seeds(name)}
        v = load(name, "val_k5_novel")
        if v is not None:
            x, o = seed_mean_values(v)
            e["val"] = {"map_at_5_mean": clustered_mean(x, o), "per_config": per_config(v),
                        "recall_at_1": clustered_mean(*seed_mean_values(v, "hit_1")),
                        "map": clustered_mean(*seed_mean_values(v, "ap")),
                        "open_set": {sc: open_set(v, sc) for sc in REJECTION_SCORES}}
            val_mean[name] = e["val"]["map_at_5_mean"]["value"]
            r5 = load(name, "train_k5_reference")
            if r5 is not None:
                e["val"]["reference_map_at_5"] = clustered_mean(*seed_mean_values(r5))
                e["val"]["reference_per_config"] = per_config(r5)
                e["val"]["novel_over_reference"] = {
                    c: e["val"]["per_config"][c]["value"] / max(e["val"]["reference_per_config"][c]["value"], 1e-12)
                    for c in CONFIGURATIONS}
        t = load(name, "test_k5_novel")
        if t is not None:
            e["test"] = _test_record(name, t)
        rep["methods"][name] = e
    shipped, rule = shipped_method(val_mean) if val_mean else (None, None)
    rep["shipped"] = shipped
    if rule:
        rep["runtime_rule"] = rule
    if shipped:
        a, objs = seed_mean_values(load(shipped, "val_k5_novel"))
        rep["best_on_validation_vs"] = {}
        for name in val_mean:
            if name != shipped:
                b, _ = seed_mean_values(load(name, "val_k5_novel"))
                rep["best_on_validation_vs"][name] = paired_difference(a, b, objs)
    if shipped:
        rep["shipped_models"] = shipped_models(rep, shipped)
    if shipped and "test" in rep["methods"][shipped]:
        a, objs = seed_mean_values(load(shipped, "test_k5_novel"))
        rep["shipped_vs"] = {}
        for name in methods:
            if name == shipped or "test" not in rep["methods"][name]:
                continue
            b, _ = seed_mean_values(load(name, "test_k5_novel"))
            rep["shipped_vs"][name] = paired_difference(a, b, objs)
    rep["fusion_pairs"] = {}
    for a_, b_ in FUSION_PAIRS:
        d = paired_on(a_, b_, "val_k5_novel")
        if d is not None:
            rep["fusion_pairs"][f"{a_} - {b_}"] = d
    # amendments 14-15: the loss pairs, on validation objects and (once) on test objects
    rep["loss_pairs"] = {}
    for split, job in (("val", "val_k5_novel"), ("test", "test_k5_novel")):
        for a_, b_ in LOSS_PAIRS:
            d = paired_on(a_, b_, job)
            if d is not None:
                rep["loss_pairs"].setdefault(split, {})[f"{a_} - {b_}"] = d
    return rep


def _in_order(d, keys):
    """d with the keys in `keys` first, in that order, then the rest as they are."""
    return {**{k: d[k] for k in keys if k in d}, **{k: v for k, v in d.items() if k not in keys}}


def _as_defined(name, setting):
    """A setting read back from JSON with its keys in METHODS' order (json.dumps of it is in the report)."""
    return next((dict(s) for s in METHODS.get(name, []) if s == setting), setting)


def saved_report(path: Path) -> dict:
    """The report as build_report() made it, from the JSON main() wrote (sorted keys): the order of every
    mapping that markdown() and figures() iterate is restored from the benchmark's definition (METHODS,
    the pair tables, seeds, scores, configurations), and the seeds are ints again."""
    rep = json.loads(path.read_text())
    names = list(METHODS)
    pair_keys = lambda pairs: [f"{a} - {b}" for a, b in pairs]
    rep["methods"] = _in_order(rep["methods"], names)
    for name, e in rep["methods"].items():
        e["setting"] = _as_defined(name, e["setting"])
    for name, tried in rep["selection"]["scores"].items():
        for s in tried:
            s["setting"] = _as_defined(name, s["setting"])
    for key in ("best_on_validation_vs", "shipped_vs"):
        if key in rep:
            rep[key] = _in_order(rep[key], names)
    rep["fusion_pairs"] = _in_order(rep.get("fusion_pairs", {}), pair_keys(FUSION_PAIRS))
    rep["loss_pairs"] = {split: _in_order(d, pair_keys(LOSS_PAIRS))
                         for split, d in _in_order(rep.get("loss_pairs", {}), ["val", "test"]).items()}
    sm = rep.get("shipped_models")
    if sm:
        sm["val_map_at_5_by_seed"] = {int(s): v for s, v in sorted(sm["val_map_at_5_by_seed"].items(), key=lambda x: int(x[0]))}
        sm["val_auroc_by_score"] = _in_order(sm["val_auroc_by_score"], REJECTION_SCORES)
        if "test" in sm:
            t = sm["test"]
            t["novel_over_reference"] = _in_order(t["novel_over_reference"], CONFIGURATIONS)
            t["vs_seed_mean_of"] = _in_order(t["vs_seed_mean_of"], names)
            t["vs_own_parent"] = _in_order(t.get("vs_own_parent", {}), names)
    return rep


def paired_on(a, b, job):
    """Method a minus method b on one job's queries (seed-means, paired, clustered by object), or None
    while either has no results there."""
    va, vb = load(a, job), load(b, job)
    if va is None or vb is None:
        return None
    x, objs = seed_mean_values(va)
    return paired_difference(x, seed_mean_values(vb)[0], objs)


def markdown(rep) -> str:
    """The report's Markdown, from build_report()'s dict or from its JSON read back (saved_report)."""
    L = header_lines(rep) + validation_lines(rep)
    ms = rep["methods"]
    tested = [n for n, e in ms.items() if "test" in e]
    if not tested:
        L.append("No method has been evaluated on test objects: see the status notes after the protocol (onnx/PROTOCOL.md).")
        return "\n".join(L) + "\n"
    L += test_lines(rep, tested) + target_lines(rep.get("shipped_models"))
    if rep.get("shipped_vs"):
        L += [f"## The shipped method ({rep['shipped']}) minus each other method (test, K = 5, mean over configurations)", ""]
        L += difference_table(rep["shipped_vs"], lambda n: ms[n]["label"], "other method")
    return "\n".join(L) + "\n"


def header_lines(rep):
    """The report's head: what it is, the difficulty, the selection on validation objects and the shipped choice."""
    ow = current().ow
    tag = f"VAT_CMR_OW_TAG={ow.tag} "
    n_train, amend = (300 if ow.tag.endswith("300") else 150), AMENDMENTS.get(ow.tag, "1-4")
    # the command forms as the committed reports (onnx/results/open_world*.md) have them: they change with those files
    L = ["# Open world: novel objects, unknown objects, methods on equal budgets", "",
         f"Generated by `{tag}onnx/open_world.sh report` (`python -m vatcmr_train ow_bench report`) from the per-query",
         f"results `onnx/open_world.sh` saved; protocol: onnx/PROTOCOL.md, the open-world protocol and amendments {amend}.",
         f"Catalogues: {', '.join(f'{k} `{v}`' for k, v in ow.catalogues.items())} (procedural; models trained on",
         f"object seed 0, {n_train} objects; validation objects seed 1 and test objects seed 2, 50 objects each, 40 enrolled",
         "with K samples, the last 10 by id never enrolled: the unknowns). Every choice is made on validation objects.",
         f"Intervals: {rep['interval']}. Chance MAP@5 with 40 enrolled objects is about 0.025.", ""]
    ms = rep["methods"]
    knn = next((x["val_map_at_5_mean"] for x in rep["selection"]["scores"].get("knn_ce", [])), None)
    if knn is not None:
        L += [f"**Difficulty** (the protocol's band: kNN on cross-entropy features at MAP@5 0.5-0.8, validation objects, "
              f"K = 5, seed 0): {knn:.3f}, " + ("in the band." if 0.5 <= knn <= 0.8 else
                                                 f"outside the band by {0.5 - knn:.3f} (the data are far harder than intended)."
                                                 if knn < 0.5 else f"above the band by {knn - 0.8:.3f}."), ""]
    L += ["## Selection on validation objects (K = 5, mean MAP@5 over the 12 configurations)", "",
          "| method | settings tried (seed 0) | chosen | seeds | validation MAP@5, seed-mean |", "|---|---|---|---|---|"]
    for name, e in ms.items():
        tried = "; ".join(f"{json.dumps(s['setting'])}: {s['val_map_at_5_mean']:.3f}" for s in rep["selection"]["scores"][name])
        val = fmt(e["val"]["map_at_5_mean"]) if "val" in e else "-"
        L.append(f"| {e['label']} | {tried} | {json.dumps(e['setting'])} | {len(e['seeds'])} | {val} |")
    rule = rep.get("runtime_rule")
    if rule:
        d = rule["variant_minus_of"]
        L += ["", f"**Best on validation objects: {rule['of']}** ({ms[rule['of']]['label']}). Its runtime variant "
              f"{rule['variant']} minus it (amendment 13, paired, validation): {d['value']:+.3f} [{d['lo']:+.3f}, {d['hi']:+.3f}], "
              + (f"not below 0, so **{rule['variant']} ships** (the faster in tract at equal accuracy)."
                 if rule["variant_ships"] else f"below 0, so **{rule['of']} ships**."), ""]
    else:
        L += ["", f"**Best on validation objects: {rep['shipped']}** ({ms[rep['shipped']]['label']})." if rep["shipped"] else "", ""]
    sm = rep.get("shipped_models")
    if sm:
        by = ", ".join(f"seed {s} {v:.3f}" for s, v in sm["val_map_at_5_by_seed"].items())
        L += [f"Its models to ship (amendment 12): seed {sm['seed']}, the best of its seeds on validation objects ({by}); "
              f"unknown-object score: {sm['rejection_score']} (validation AUROC: "
              + ", ".join(f"{k} {v:.3f}" for k, v in sm["val_auroc_by_score"].items()) + ").", ""]
    L += latency_lines()
    return L


def validation_lines(rep):
    """The validation objects' section, when any method has validation results."""
    ms, L = rep["methods"], []
    vald = [n for n, e in ms.items() if "val" in e]
    if vald:
        L += ["## Validation objects, K = 5: MAP@5 per configuration (seed-mean)", "",
              "| method | seeds | " + " | ".join(short(c) for c in CONFIGURATIONS) + " | mean [95% CI] | Recall@1 | mAP | training objects, new samples: MAP@5 | novel / training, worst configuration |",
              "|---|---|" + "---|" * (len(CONFIGURATIONS) + 5)]
        for n in sorted(vald, key=lambda n: -ms[n]["val"]["map_at_5_mean"]["value"]):
            e = ms[n]["val"]
            L.append(f"| {ms[n]['label']} | {len(ms[n]['seeds'])} | " + " | ".join(f"{e['per_config'][c]['value']:.3f}" for c in CONFIGURATIONS)
                     + f" | {fmt(e['map_at_5_mean'])} | {e['recall_at_1']['value']:.3f} | {e['map']['value']:.3f} | "
                     + (f"{fmt(e['reference_map_at_5'])} | {min(e['novel_over_reference'].values()):.2f} |"
                        if "reference_map_at_5" in e else "- | - |"))
        L += ["", "Unknown objects on validation (the last 10 by id, never enrolled; mean over configurations and seeds):", ""]
        L += open_set_table(ms, vald, "val")
        if rep.get("best_on_validation_vs"):
            L += ["", f"The shipped method ({rep['shipped']}) minus each other method, validation objects, mean over configurations:", ""]
            L += difference_table(rep["best_on_validation_vs"], lambda n: ms[n]["label"], "other method")
        L += tsne_links("val")
        if rep.get("fusion_pairs"):
            L += ["", "Fusion, validation objects, mean over configurations (paired, clustered by object):", ""]
            L += difference_table(rep["fusion_pairs"], lambda k: k, "fusion pair")
        L += loss_pair_lines(rep, "val", ms)
        L.append("")
    return L


def test_lines(rep, tested):
    """The test objects' tables of the methods in `tested`: headline, K and gallery, unknown objects, conditions."""
    ms, L = rep["methods"], []
    L += ["## Headline: test objects, K = 5, nominal, MAP@5 per configuration (seed-mean)", "",
          "| method | " + " | ".join(short(c) for c in CONFIGURATIONS) + " | mean [95% CI] |",
          "|---|" + "---|" * (len(CONFIGURATIONS) + 1)]
    for n in tested:
        e = ms[n]["test"]
        L.append(f"| {ms[n]['label']} | " + " | ".join(f"{e['k5']['per_config'][c]['value']:.3f}" for c in CONFIGURATIONS)
                 + f" | {fmt(e['k5']['map_at_5'])} |")
    L += ["", "## K and gallery (mean over configurations)", "",
          "| method | K | MAP@5 (min(R,5)) | MAP@5 (min(|G|,5)) | Recall@1 | mAP | mixed gallery MAP@5 | training objects, new samples MAP@5 |",
          "|---|---|---|---|---|---|---|---|"]
    for n in tested:
        for k in KS:
            r = ms[n]["test"].get(f"k{k}", {})
            g = lambda key: fmt(r[key]) if key in r else "-"
            L.append(f"| {ms[n]['label']} | {k} | {g('map_at_5')} | {g('map_at_5_ref')} | {g('recall_at_1')} | {g('map')} | "
                     f"{g('mixed_map_at_5')} | {g('reference_map_at_5')} |")
    L += ["", "## Unknown objects (10 never-enrolled test objects; mean over configurations and seeds)", ""]
    L += open_set_table(ms, tested, "test")
    L += ["", "## Conditions (test objects under the robot and harsh presets, K = 5, mean MAP@5)", "",
          "| method | nominal | robot | harsh |", "|---|---|---|---|"]
    for n in tested:
        c = ms[n]["test"]["conditions"]
        L.append(f"| {ms[n]['label']} | " + " | ".join(fmt(c[k]) if k in c else "-" for k in ("nominal", "robot", "harsh")) + " |")
    L += ["", f"![degradation]({stem()}_conditions.png)", ""]
    L += loss_pair_lines(rep, "test", ms)
    L += tsne_links("test")
    return L


def target_lines(sm):
    """The targets, measured on the shipped models (shipped_models' record), once they are scored on test objects."""
    if not (sm and "test" in sm):
        return []
    t = sm["test"]
    worst = min(t["novel_over_reference"], key=t["novel_over_reference"].get)
    n_ok = sum(v >= 0.85 for v in t["novel_over_reference"].values())
    yes = lambda b: "met" if b else "**missed**"
    g = t["targets"]
    L = [f"## Targets, on the shipped models ({sm['method']} seed {sm['seed']}; test objects, K = 5, nominal)", "",
         "| target | measured | |", "|---|---|---|",
         f"| novel-object MAP@5 at least 0.85 x new samples of training objects, every configuration | "
         f"{n_ok} of 12 at or above 0.85; worst {t['novel_over_reference'][worst]:.2f} ({worst}) | "
         f"{yes(g['novel_over_reference_at_least_0.85_on_every_configuration'])} |",
         f"| mean unknown-object AUROC at least 0.9 ({sm['rejection_score']}) | {fmt(t['auroc'])} | {yes(g['mean_auroc_at_least_0.9'])} |",
         "| above every other method (mean over configurations, clustered interval excluding 0) | "
         + "; ".join(f"{n} {d['value']:+.3f} [{d['lo']:+.3f}, {d['hi']:+.3f}]" for n, d in t["vs_seed_mean_of"].items())
         + "".join(f" (its own parent, amendment 13, beside the target: {n} {d['value']:+.3f} [{d['lo']:+.3f}, {d['hi']:+.3f}])"
                   for n, d in t.get("vs_own_parent", {}).items())
         + f" | {yes(g['above_every_other_method'])} |", "",
         "Per configuration (novel MAP@5 / new samples of training objects): "
         + "; ".join(f"{short(c)} {t['novel_per_config'][c]['value']:.3f} / {t['reference_per_config'][c]['value']:.3f}"
                     f" = {t['novel_over_reference'][c]:.2f}" for c in CONFIGURATIONS) + ".", ""]
    return L


def latency_lines():
    """Amendment 13's image-encoder candidates in tract and onnxruntime (the committed
    results/encoder_latency.json of `python -m vatcmr_train encoder_latency`), when it is there."""
    p = RESULTS / "encoder_latency.json"
    if not p.is_file():
        return []
    d = json.loads(p.read_text())
    L = [f"Image-encoder latency (amendment 13; `python -m vatcmr_train encoder_latency`, {d['when']}, batch 1, "
         f"one thread, medians of {d['rounds']} rounds of {d['iters']}; `infonce` runs `small`, `infonce_patch3` `patch3`):", "",
         "| backbone | M multiply-adds | tract ms | onnxruntime ms | tract / onnxruntime |", "|---|---|---|---|---|"]
    for k, r in d["kinds"].items():
        L.append(f"| {k} | {r['macs'] / 1e6:.1f} | {r['tract_ms']:.3f} | {r['ort_ms']:.3f} | {r['tract_over_ort']:.2f} |")
    return L + [""]


def tsne_path(split):
    return RESULTS / f"{stem()}_tsne_{split}.png"


def tsne_links(split):
    """The t-SNE figure of `ow_bench tsne --split SPLIT`, when it was drawn."""
    if not tsne_path(split).is_file():
        return []
    what = "validation" if split == "val" else "test"
    return ["", f"t-SNE of {what} objects in the shipped models' space (`ow_bench tsne --split {split}`):", "",
            f"![t-SNE of {what} objects]({tsne_path(split).name})", ""]


def figures(rep, out=RESULTS):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=100)
    conds = ["nominal", "robot", "harsh"]
    for n, e in rep["methods"].items():
        c = e.get("test", {}).get("conditions", {})
        if len(c) < 3:
            continue
        y = [c[k]["value"] for k in conds]
        err = [[c[k]["value"] - c[k]["lo"] for k in conds], [c[k]["hi"] - c[k]["value"] for k in conds]]
        ax.errorbar(conds, y, yerr=err, marker="o", capsize=3, label=n)
    ax.set_ylabel("test objects, K = 5: mean MAP@5")
    ax.set_title("Degradation under robot-like sensing (test time only)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(Path(out) / f"{stem()}_conditions.png", metadata={"Software": None})
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train ow_report", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--from-json", nargs="?", const=True, default=None, metavar="JSON",
                   help="write only the .md and the conditions figure, from the report's JSON (default: "
                        "results/<stem>.json of VAT_CMR_OW_TAG; no saved results needed)")
    p.add_argument("--out", default=str(RESULTS), help="where the files go (default onnx/results)")
    a = p.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.from_json:
        src = RESULTS / f"{stem()}.json" if a.from_json is True else Path(a.from_json)
        if src.stem != stem():
            raise SystemExit(f"--from-json {src}: VAT_CMR_OW_TAG={current().ow.tag} writes {stem()}.*, not {src.stem}.*")
        rep = saved_report(src)
    else:
        rep = build_report()
        (out / f"{stem()}.json").write_text(json.dumps(rep, indent=1, sort_keys=True) + "\n")
    (out / f"{stem()}.md").write_text(markdown(rep))
    if any("test" in e for e in rep["methods"].values()):
        figures(rep, out)
    print(f"wrote {out / (stem() + '.md')}")
