"""Write onnx/results/: Tables I-III (Markdown + JSON) beside the paper's numbers, plots.

Inputs are the result.json files of the runs and the baselines JSON; nothing is
typed in except the paper's published numbers (PAPER_* below). Each table's
Markdown is rendered from the rows its JSON holds (table*_lines, table*_text), so
`--from-json DIR` writes the .md files again from the table*.json in DIR alone,
through the same rendering (onnx/render_tables.sh checks them byte for byte).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from vatcmr.constants import BUNDLE_PAIRS, CONFIGURATIONS

from .common import run_dir, write_json

# The notes under the tables (the schedules and data that produced them), so that the
# committed commands (train_default.sh, run_ablation.sh) regenerate the files whole.
T1_NOTE = (
    'VAT-CMR (ours): the paper-catalogue robot-preset bundles (`onnx/models/paper`, dominant modality'
    ' audio), 4,500 test queries vs the 25,500-sample train gallery. Encoders: pre_vision, pre_touch '
    'and ce_audio 2 epochs each at batch 32 (Adam 1e-3). Triplet stage: negatives mined in the batch '
    '(batch-hard), 30 epochs over all train anchors, batch 64, Adam 1e-4, best validation epoch. '
    '"Paper\'s triplet schedule": the same encoders, the paper\'s random negatives, 5 epochs x 4,096 '
    'anchors. CCA (ours): closed-form CCA, 20 components, on 64-d PCA features (vision: 16x16x3 '
    'pooled pixels; touch: per-channel log magnitude spectrum, lowest 16x16 frequencies; audio: '
    '256-band log spectrum); MAP@5 normalised by hits in the top 5 is in baselines.json. ObjectFolder'
    ' (ours): DSCMR-style heads on the same frozen encoder features, fused side = mean of the two '
    'common representations, 30 epochs at Adam 1e-3. Paper values for the three pair->single rows '
    "come from the paper's Table II (best dominant modality); its Table I has no such rows. Dataset: "
    'generator 1.1.0 (the default). Last column: VAT-CMR minus ObjectFolder, the mean of the '
    'per-query AP@5 differences with its 95% paired bootstrap interval (10,000 resamples of the 4,500'
    ' test queries, `python -m vatcmr_train paired`, results/paired.json); tie = the interval '
    'contains 0.'
)
T23_NOTE = (
    'Short schedule common to every cell (onnx/run_ablation.sh, 2026-12-14): image encoders start '
    "from the headline run's pre_vision/pre_touch, the audio encoder from random initialisation (as "
    'in the reference code) and it is trained only when audio is dominant (or in the joint cells); '
    'stage-1 CE 1 epoch at batch 32 on a stratified 6,000-sample subset of train; triplet stage with '
    "the paper's random negatives, 5 epochs x 2,048 anchors, batch 64, Adam 1e-4; 4,500 test queries "
    'vs the full 25,500-sample train gallery. Joint = one CE on a head over [query feature, fused '
    'feature], one model per query modality, all branches and the fusion trained. No attention = '
    'concatenation [a, b] + linear 400->200 in place of the multi-head attention.'
)

# Paper Table I: (ours, CCA, ObjectFolder); None = not reported.
PAPER_T1 = {
    "vision->touch": (0.93, 0.44, 0.51), "vision->audio": (0.90, 0.54, 0.51), "vision->touch+audio": (0.96, None, 0.67),
    "touch->vision": (0.87, 0.46, 0.58), "touch->audio": (0.84, 0.33, 0.73), "touch->vision+audio": (0.85, None, 0.75),
    "audio->vision": (0.77, 0.37, 0.52), "audio->touch": (0.77, 0.51, 0.63), "audio->vision+touch": (0.81, None, 0.69),
}
# Paper Table II: dominant audio, vision, touch, joint.
PAPER_T2 = {
    "audio->vision+touch": (0.81, 0.04, 0.02, 0.76), "touch->vision+audio": (0.82, 0.85, 0.82, 0.81),
    "vision->touch+audio": (0.90, 0.86, 0.96, 0.68), "vision+touch->audio": (0.94, 0.06, 0.08, 0.81),
    "vision+audio->touch": (0.77, 0.93, 0.90, 0.69), "touch+audio->vision": (0.78, 0.82, 0.85, 0.71),
}
# Paper Table III: (attention, dominant) -> (audio, vision, touch query)
PAPER_T3 = {(False, False): (0.69, 0.67, 0.75), (False, True): (0.77, 0.96, 0.78),
            (True, False): (0.76, 0.68, 0.81), (True, True): (0.81, 0.96, 0.85)}
T2_ROWS = list(PAPER_T2)
DOMS = ("audio", "vision", "touch", "joint")
T3_QUERIES = ("audio", "vision", "touch")   # Table III's columns: the query modality (its fused pair retrieved)


def load_result(run):
    p = run_dir(run) / "result.json"
    return json.loads(p.read_text()) if p.is_file() else None


def config_table(result, split="test"):
    """{config: {"map_at_5", "map"}} of a run on its `split` queries ("val" only for runs that recorded it)."""
    out = {}
    for b in result["bundles"].values():
        out.update(b.get(split, {}))
    return out


def f2(x):
    return "—" if x is None else f"{x:.2f}"


def f3(x):
    """Three decimals where the compared numbers sit within 0.01 of each other."""
    return "—" if x is None else f"{x:.3f}"


def paired_cell(p):
    """'+0.0134 [+0.0110, +0.0158] win' from one configuration of paired.json."""
    if p is None:
        return "—"
    lo, hi = p["ci95"]
    return f"{p['difference']:+.4f} [{lo:+.4f}, {hi:+.4f}] {p['verdict']}"


def table1(head, base, faithful=None, paired=None):
    """faithful: the run with the paper's triplet schedule (random negatives), shown beside the head.
    paired: paired.json (VAT-CMR minus ObjectFolder per query, bootstrap interval)."""
    ours = config_table(head)
    plain = config_table(faithful) if faithful else {}
    pc = (paired or {}).get("configurations", {})
    rows = []
    for c in CONFIGURATIONS:
        p = PAPER_T1.get(c)
        if p is None:  # the reverse fused configurations: best dominant of paper Table II
            p = (max(PAPER_T2[c]), None, None)
        cca = base.get("cca", {}).get(c, {}).get("map_at_5")
        of = base.get("objectfolder", {}).get(c, {}).get("map_at_5")
        row = {"config": c, "ours": ours.get(c, {}).get("map_at_5"), "ours_map": ours.get(c, {}).get("map"),
               "cca": cca, "cca_map": base.get("cca", {}).get(c, {}).get("map"), "objectfolder": of,
               "objectfolder_map": base.get("objectfolder", {}).get(c, {}).get("map"),
               "paper_ours": p[0], "paper_cca": p[1], "paper_objectfolder": p[2],
               "ours_paper_schedule": plain.get(c, {}).get("map_at_5"),
               "ours_paper_schedule_map": plain.get(c, {}).get("map"), "vs_objectfolder": pc.get(c)}
        rows.append(row)
    return rows, table1_lines(rows)


def table1_lines(rows):
    """Table I's Markdown rows from its JSON rows (table1.json "rows")."""
    md = ["| Query | Retrieval | VAT-CMR MAP@5 (ours) | mAP (ours) | VAT-CMR, paper's triplet schedule | CCA (ours) | ObjectFolder (ours) | OF mAP (ours) | VAT-CMR (paper) | CCA (paper) | ObjectFolder (paper) | ours - OF, 95% CI |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        q, r = row["config"].split("->")
        md.append(f"| {q} | {r} | {f3(row['ours'])} | {f3(row['ours_map'])} | {f3(row['ours_paper_schedule'])} | {f2(row['cca'])} "
                  f"| {f3(row['objectfolder'])} | {f3(row['objectfolder_map'])} | {f2(row['paper_ours'])} | {f2(row['paper_cca'])} "
                  f"| {f2(row['paper_objectfolder'])} | {paired_cell(row['vs_objectfolder'])} |")
    return md


def table2(t2):
    rows = []
    tabs = {d: (config_table(t2[d]) if t2.get(d) else {}) for d in DOMS}
    for c in T2_ROWS:
        vals = [tabs[d].get(c, {}).get("map_at_5") for d in DOMS]
        rows.append({"config": c, **{d: v for d, v in zip(DOMS, vals)},
                     **{f"paper_{d}": v for d, v in zip(DOMS, PAPER_T2[c])}})
    return rows, table2_lines(rows)


def table2_lines(rows):
    """Table II's Markdown rows from its JSON rows (table2.json "rows")."""
    md = ["| Query | Retrieval | Audio | Vision | Touch | Joint | paper: Audio | Vision | Touch | Joint |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        q, r = row["config"].split("->")
        md.append(f"| {q} | {r} | " + " | ".join(f2(row[d]) for d in DOMS) + " | "
                  + " | ".join(f2(row[f"paper_{d}"]) for d in DOMS) + " |")
    return md


def table3(t2, t3c):
    """Columns: query audio (A->V+T), vision (V->T+A), touch (T->V+A)."""
    cols = [("audio", "audio->vision+touch"), ("vision", "vision->touch+audio"), ("touch", "touch->vision+audio")]
    tabs2 = {d: (config_table(t2[d]) if t2.get(d) else {}) for d in DOMS}
    tabs3 = {d: (config_table(t3c[d]) if t3c.get(d) else {}) for d in DOMS}
    rows = []
    # The dominant modality of the ✓ rows: the best of Table II per query on the validation
    # split; runs trained before train.py recorded validation scores fall back to test, and say so.
    doms = [d for d in ("audio", "vision", "touch") if t2.get(d)]
    choose_on = "val" if doms and all(b.get("val") for d in doms for b in t2[d]["bundles"].values()) else "test"
    tabs_choice = {d: config_table(t2[d], choose_on) for d in doms}
    best_dom, scores = {}, {}
    for q, c in cols:
        cand = {d: tabs_choice[d].get(c, {}).get("map_at_5") for d in doms}
        scores[q] = cand = {d: v for d, v in cand.items() if v is not None}
        best_dom[q] = max(cand, key=cand.get) if cand else None
    for att in (False, True):
        for dom in (False, True):
            tabs = tabs2 if att else tabs3
            vals = []
            for q, c in cols:
                d = best_dom[q] if dom else "joint"
                vals.append(tabs.get(d, {}).get(c, {}).get("map_at_5") if d else None)
            rows.append({"attention": att, "dominant": dom, "values": dict(zip([q for q, _ in cols], vals)),
                         "paper": dict(zip([q for q, _ in cols], PAPER_T3[(att, dom)]))})
    return rows, table3_lines(rows), best_dom, choose_on, scores


def table3_lines(rows):
    """Table III's Markdown rows from its JSON rows (table3.json "rows")."""
    md = ["| Attention | Dominant modality | Audio query | Vision query | Touch query | paper: Audio | Vision | Touch |",
          "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        md.append(f"| {'✓' if row['attention'] else ''} | {'✓' if row['dominant'] else ''} | "
                  + " | ".join(f2(row["values"][q]) for q in T3_QUERIES) + " | "
                  + " | ".join(f2(row["paper"][q]) for q in T3_QUERIES) + " |")
    return md


def table1_text(lines, note=T1_NOTE):
    """table1.md: the title, the table and the note under it."""
    return "# Table I: cross-modal retrieval, MAP@5\n\n" + "\n".join(lines) + "\n\n" + note + "\n"


def table2_text(lines, note=T23_NOTE):
    """table2.md: the title, the table and the note under it."""
    return "# Table II: dominant modality (MAP@5)\n\n" + "\n".join(lines) + "\n\n" + note + "\n"


def table3_text(lines, best, chosen_on, scores, note=T23_NOTE):
    """table3.md: the table, the dominant modality of its ✓ rows and the split and scores it was chosen on."""
    return ("# Table III: ablation (MAP@5, query -> fused pair)\n\n" + "\n".join(lines)
            + f"\n\nDominant modality used in the ✓ rows (best of Table II per query, on the "
            + ("validation" if chosen_on == "val" else "test (these runs predate validation scores)")
            + f" split): {best}\n\n"
            + "The candidates' MAP@5 there (Table II's runs, dominant modality: score): "
            + "; ".join(f"{q} query " + ", ".join(f"{d} {v:.4f}" for d, v in sc.items())
                        for q, sc in scores.items()) + "\n\n"
            + note + "\n")


def render_saved(src: Path, out: Path, t1_note=T1_NOTE, t23_note=T23_NOTE) -> list:
    """Write out/table{1,2,3}.md from src/table{1,2,3}.json alone (those of them that are there), through the
    rendering a run's tables go through: every number of a table's .md is in its .json. Returns the paths written."""
    load = lambda n: json.loads((src / f"{n}.json").read_text()) if (src / f"{n}.json").is_file() else None
    texts = {}
    if (t1 := load("table1")) is not None:
        texts["table1.md"] = table1_text(table1_lines(t1["rows"]), t1_note)
    if (t2 := load("table2")) is not None:
        texts["table2.md"] = table2_text(table2_lines(t2["rows"]), t23_note)
    if (t3 := load("table3")) is not None:
        texts["table3.md"] = table3_text(table3_lines(t3["rows"]), t3["best_dominant_per_query"],
                                         t3["dominant_chosen_on"], t3["dominant_scores"], t23_note)
    if not texts:
        raise SystemExit(f"--from-json {src}: no table1.json, table2.json or table3.json there")
    out.mkdir(parents=True, exist_ok=True)
    for name, text in texts.items():
        (out / name).write_text(text)
    return [out / name for name in texts]


def plot_curve(head, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    hist = head["bundles"]["vt"]["val_history"]
    plt.figure(figsize=(7, 4))
    for c in hist[0]["val_map_at_5"]:
        plt.plot([h["epoch"] for h in hist], [h["val_map_at_5"][c] for h in hist], label=c,
                 lw=2.5 if c == "audio->vision+touch" else 1)
    plt.xlabel("triplet epoch"); plt.ylabel("validation MAP@5"); plt.grid(alpha=.3); plt.legend(fontsize=8)
    plt.title("Validation MAP@5 during triplet training (bundle vision+touch)")
    plt.tight_layout(); plt.savefig(out, dpi=110); plt.close()


def plot_tsne(run, out, classes=(0, 4, 8, 12, 16), n_per=60, seed=0):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import torch
    from sklearn.manifold import TSNE
    from vatcmr_train.stages import BundleHead, embed_split
    rd = run_dir(run)
    z = np.load(rd / "features_shared.npz")
    lab = {s: np.load(Path(json.loads((rd / "result.json").read_text())["tensor_cache"]) / f"{s}_labels.npy")
           for s in ("train", "test")}
    rng = np.random.default_rng(seed)
    pick = {s: np.concatenate([rng.permutation(np.flatnonzero(lab[s] == c))[:n_per] for c in classes])
            for s in ("train", "test")}
    torch.manual_seed(seed)
    init = BundleHead(BUNDLE_PAIRS["vt"]).eval()          # the fusion as the triplet stage starts
    trained = BundleHead(BUNDLE_PAIRS["vt"])
    trained.load_state_dict(torch.load(rd / "head_vt.pt"))
    trained.eval()
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, title, stage in ((axes[0], "after cross-entropy", "ce"), (axes[1], "after triplet", "triplet")):
        qa = z["test_audio"][pick["test"]]
        fv, ft = z["train_vision"][pick["train"]], z["train_touch"][pick["train"]]
        with torch.no_grad():
            if stage == "ce":
                fused = init.fusion(torch.from_numpy(fv), torch.from_numpy(ft)).numpy()
                pts = np.concatenate([qa, fused])
            else:
                pts = np.concatenate([embed_split(trained, {"audio": qa}, ("audio",)),
                                      embed_split(trained, {"vision": fv, "touch": ft}, ("vision", "touch"))])
        pts = (pts - pts.mean(0)) / (pts.std(0) + 1e-6)
        y2 = TSNE(2, random_state=seed, init="pca", perplexity=30).fit_transform(pts)
        nq = len(qa)
        ll = np.concatenate([lab["test"][pick["test"]], lab["train"][pick["train"]]])
        for i, c in enumerate(classes):
            col = plt.cm.tab10(i)
            m = ll[:nq] == c
            ax.scatter(y2[:nq][m, 0], y2[:nq][m, 1], marker="^", s=14, color=col, label=f"class {c} audio query")
            m = ll[nq:] == c
            ax.scatter(y2[nq:][m, 0], y2[nq:][m, 1], marker="o", s=8, color=col, alpha=.5)
        ax.set_title(f"{title}: audio test queries (^) vs vision+touch gallery (o)", fontsize=9)
        ax.set_xticks([]); ax.set_yticks([])
    axes[0].legend(fontsize=6, loc="best")
    plt.tight_layout(); plt.savefig(out, dpi=110); plt.close()


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m vatcmr_train results", description=__doc__)
    p.add_argument("--head", default=None,
                   help="headline run (Table I and the plots; without it table1.* and the PNGs are left as they are)")
    p.add_argument("--baselines", default=None, help="baselines.json (Table I's comparison columns)")
    p.add_argument("--faithful", default=None, help="run trained with the paper's triplet schedule (random negatives)")
    p.add_argument("--paired", default=None, help="paired.json of the paired stage (the ours - OF column)")
    p.add_argument("--t2", default="", help="dominant=run pairs, e.g. audio=t2_audio,vision=t2_vision,...")
    p.add_argument("--t3-concat", default="", help="dominant=run pairs for the concatenation rows")
    p.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "results"))
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--t1-note", default=T1_NOTE, help="text under Table I (default: the shipped schedule and dataset)")
    p.add_argument("--t23-note", default=T23_NOTE, help="text under Tables II and III (default: run_ablation.sh's schedule)")
    p.add_argument("--from-json", default=None, metavar="DIR",
                   help="write only table{1,2,3}.md, from the table{1,2,3}.json in DIR (no run needed; --out: where)")
    a = p.parse_args(argv)
    out = Path(a.out); out.mkdir(parents=True, exist_ok=True)
    if a.from_json:
        for path in render_saved(Path(a.from_json), out, a.t1_note, a.t23_note):
            print(f"wrote {path}")
        return
    parse = lambda s: {k: load_result(v) for k, v in (kv.split("=") for kv in s.split(",") if kv)}
    t2, t3c = parse(a.t2), parse(a.t3_concat)
    if not a.head and not t2:
        raise SystemExit("nothing to write: give --head (Table I) and/or --t2 (Tables II and III)")
    if a.head:
        head = load_result(a.head)
        base = json.loads(Path(a.baselines).read_text()) if a.baselines and Path(a.baselines).is_file() else {}
        paired = json.loads(Path(a.paired).read_text()) if a.paired and Path(a.paired).is_file() else None
        r1, md1 = table1(head, base, load_result(a.faithful) if a.faithful else None, paired)
        write_json(out / "table1.json", {"rows": r1, "metric": "MAP@5 (and full mAP), test queries vs train gallery",
                                         "headline_args": head["args"],
                                         "faithful_args": load_result(a.faithful)["args"] if a.faithful else None, "timings_s": head.get("timings_s")})
        (out / "table1.md").write_text(table1_text(md1, a.t1_note))
        print("\n".join(md1))
    else:
        print(f"Table I: no --head run given, {out}/table1.* and the plots left as they are (onnx/train_default.sh writes them)")
    if t2:   # Tables II and III need run_ablation.sh's cells; without them the committed files stay
        r2, md2 = table2(t2)
        r3, md3, best, chosen_on, scores = table3(t2, t3c)
        write_json(out / "table2.json", {"rows": r2, "schedules": {d: (t2[d]["args"] if t2.get(d) else None) for d in DOMS}})
        write_json(out / "table3.json", {"rows": r3, "best_dominant_per_query": best, "dominant_chosen_on": chosen_on,
                                         "dominant_scores": scores,
                                         "schedules_concat": {d: (t3c[d]["args"] if t3c.get(d) else None) for d in DOMS}})
        (out / "table2.md").write_text(table2_text(md2, a.t23_note))
        (out / "table3.md").write_text(table3_text(md3, best, chosen_on, scores, a.t23_note))
        print(); print("\n".join(md2)); print(); print("\n".join(md3))
    else:
        print(f"Tables II and III: no --t2 runs given, {out}/table2.* and table3.* left as they are (onnx/run_ablation.sh writes them)")
    if a.head and not a.no_plots:
        plot_curve(head, out / "val_map_curve.png")
        plot_tsne(a.head, out / "tsne.png")
