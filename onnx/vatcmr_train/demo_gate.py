"""Amendment 20 to v2: the demo gate. `vat-cmr demo` run on demo-shaped groups of validation objects by two model
sets; this module reads the transcripts and says whether the candidate's share of right answers is at least the
incumbent's.

    onnx/protocol_v2.sh demogate CANDIDATE DIR INCUMBENT DIR   # the runs, then this summary
    python -m vatcmr_train v2 demo-gate --dir <runs>/v2/demo_gate --candidate A --incumbent B

A transcript is `<dir>/<name>/seed<S>_first<F>.txt`, one demo's stdout. Its result lines are the demo's table:
time, configuration, true object (` (new)` when never enrolled), retrieved object, verdict, ok, rolling accuracy.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

# amendment 20: the validation seed read by the rule, and the demo's own seed, reported beside it only
RULE_SEED = 11
SHOWN_SEED = 9
N_RESAMPLES = 2000
LINE = re.compile(r"^\s*\d+\.\d\s+(?P<config>\S+)\s+(?P<true>\S+)(?P<new> \(new\))?\s+(?P<got>\S+)\s+"
                  r"(?P<verdict>known|unknown)\s+(?P<ok>yes|no)\s+\d+%$")
ACCURACY = re.compile(r"^accuracy: (\d+)/(\d+) ")


def tally(path) -> dict:
    """One demo's counts: queries and right answers, enrolled queries and those called known, never-enrolled
    queries and those called unknown. Checked against the demo's own accuracy line, so that a changed table
    format fails here rather than counting nothing."""
    t = {"queries": 0, "right": 0, "known_shown": 0, "known_accepted": 0, "unknown_shown": 0, "unknown_called": 0}
    summary = None
    for line in Path(path).read_text().splitlines():
        if (m := ACCURACY.match(line)):
            summary = (int(m[1]), int(m[2]))
        if not (m := LINE.match(line)):
            continue
        new, known, ok = m["new"] is not None, m["verdict"] == "known", m["ok"] == "yes"
        t["queries"] += 1
        t["right"] += ok
        t["unknown_shown" if new else "known_shown"] += 1
        t["unknown_called" if new else "known_accepted"] += (not known) if new else known
    if summary != (t["right"], t["queries"]):
        raise SystemExit(f"{path}: the result lines give {t['right']}/{t['queries']}, the demo's accuracy line "
                         f"{'is missing' if summary is None else '%d/%d' % summary} (an unfinished run or a changed format)")
    return t


def groups(folder, name, seed) -> dict:
    """{first object: tally} of one model set's transcripts at one object seed."""
    out = {}
    for p in sorted(Path(folder, name).glob(f"seed{seed}_first*.txt")):
        out[int(p.stem.split("_first")[1])] = tally(p)
    return out


def _share(ts, num, den):
    d = sum(t[den] for t in ts)
    return sum(t[num] for t in ts) / d if d else float("nan")


def measures(ts) -> dict:
    """The pooled measures of a list of tallies."""
    return {"queries": sum(t["queries"] for t in ts), "right": _share(ts, "right", "queries"),
            "known_accepted": _share(ts, "known_accepted", "known_shown"),
            "unknown_called": _share(ts, "unknown_called", "unknown_shown")}


def gate(folder, candidate, incumbent, seed=RULE_SEED) -> dict:
    """Amendment 20's gate on one object seed: both sets' pooled measures over the groups both ran, the
    per-group differences in right answers, a bootstrap interval over groups, and whether it holds (the
    candidate's share of right answers at least the incumbent's)."""
    a, b = groups(folder, candidate, seed), groups(folder, incumbent, seed)
    common = sorted(set(a) & set(b))
    if not common:
        raise SystemExit(f"{folder}: no group of object seed {seed} that both {candidate} and {incumbent} ran")
    ta, tb = [a[g] for g in common], [b[g] for g in common]
    rng = np.random.default_rng(0)
    draws = rng.integers(0, len(common), size=(N_RESAMPLES, len(common)))
    diffs = [measures([ta[i] for i in d])["right"] - measures([tb[i] for i in d])["right"] for d in draws]
    ma, mb = measures(ta), measures(tb)
    return {"seed": seed, "groups": common, "candidate": candidate, "incumbent": incumbent,
            "measures": {candidate: ma, incumbent: mb},
            "per_group": [{"first": g, candidate: a[g]["right"] / a[g]["queries"], incumbent: b[g]["right"] / b[g]["queries"]}
                          for g in common],
            "difference": {"value": ma["right"] - mb["right"], "lo": float(np.percentile(diffs, 2.5)),
                           "hi": float(np.percentile(diffs, 97.5))},
            "holds": bool(ma["right"] >= mb["right"])}


def summary(folder, candidate, incumbent) -> dict:
    """The rule's reading (seed 11) and, where both ran it, the demo's own seed (reported, never read)."""
    out = {"rule": gate(folder, candidate, incumbent)}
    if groups(folder, candidate, SHOWN_SEED) and groups(folder, incumbent, SHOWN_SEED):
        out["demo_seed"] = gate(folder, candidate, incumbent, SHOWN_SEED)
    return out


def lines(s) -> list:
    """A markdown table of a summary."""
    r = s["rule"]
    c, i = r["candidate"], r["incumbent"]
    out = ["| object seed | groups | model set | queries | right | enrolled called known | never enrolled called unknown |",
           "|---|---|---|---|---|---|---|"]
    for g in [r] + ([s["demo_seed"]] if "demo_seed" in s else []):
        for who in (c, i):
            m = g["measures"][who]
            out.append(f"| {g['seed']}{' (the demo, not read)' if g['seed'] == SHOWN_SEED else ''} | {len(g['groups'])} | "
                       f"{who} | {m['queries']} | {m['right']:.3f} | {m['known_accepted']:.3f} | {m['unknown_called']:.3f} |")
    d = r["difference"]
    out += ["", f"Right answers, {c} minus {i}, object seed {r['seed']}: {d['value']:+.3f} [{d['lo']:+.3f}, "
            f"{d['hi']:+.3f}] (groups resampled). The gate **{'holds' if r['holds'] else 'fails'}**."]
    return out
