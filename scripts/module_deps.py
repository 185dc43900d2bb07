#!/usr/bin/env python3
"""Module layers of src/ from the code's real `use` lines and `crate::` paths.

Prints one line per top-level module of the library (`src/<module>/` or
`src/<module>.rs`): the other top-level modules it refers to through
`crate::<module>` (or `vat_cmr::<module>` from the binary's `cli`; in `use` lines or inline paths), and whether it imports
ros2_client or rustdds. `--dot` prints a Graphviz graph instead; `--check` also places each module
in the layer table below and lists every import of a module in a higher
layer, every import cycle between modules, and every import of the generator
(`dataset`) by a core module (CORE below; exit status 1 if any).

The tree of an older revision, for a before/after picture:
    git archive REV src | tar -x -C /tmp/before && python3 scripts/module_deps.py --check /tmp/before/src
Usage: python3 scripts/module_deps.py [--dot | --check] [SRC_DIR]
"""
import pathlib
import re
import sys


def top_module(src: pathlib.Path, f: pathlib.Path) -> str:
    rel = f.relative_to(src)
    if len(rel.parts) == 1:
        return rel.stem
    return rel.parts[0]


def strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    return "\n".join(line.split("//", 1)[0] for line in text.splitlines())


def cfg_test_free(text: str) -> str:
    # Drop `#[cfg(test)] mod tests { ... }` (tests may reach anywhere).
    i = text.find("#[cfg(test)]")
    return text if i < 0 else text[:i]


def edges(src: pathlib.Path):
    deps, dds = {}, {}
    for f in sorted(src.rglob("*.rs")):
        m = top_module(src, f)
        if m in ("lib", "main"):
            continue
        text = strip_comments(cfg_test_free(f.read_text()))
        d = deps.setdefault(m, set())
        # `use crate::{a, b::c}` and inline `crate::a::...`
        for group in re.findall(r"(?:crate|vat_cmr)::\{([^}]*)\}", text):
            d.update(x.strip().split("::")[0] for x in group.split(",") if x.strip())
        d.update(re.findall(r"(?:crate|vat_cmr)::([a-z_][a-z0-9_]*)", text))
        if re.search(r"\b(ros2_client|rustdds)\b", text):
            dds[m] = True
        d.discard(m)
        d.discard("")
    return deps, dds


# Bottom to top (docs/architecture.md). Modules of older trees are placed by
# what they held: `retrieval` (names, search and the pipeline) by its highest
# part, `split` with the dataset.
LAYERS = [
    ["wire", "modality", "codec", "dataset", "split", "hash"],
    ["preprocess", "bag"],
    ["bundle", "search", "evidence"],
    ["pipeline", "gallery", "retrieval"],
    ["live", "eval", "enrol", "sim"],
    ["ros", "replay"],
    ["cli"],
]
LAYER = {m: i for i, ms in enumerate(LAYERS) for m in ms}

# The retrieval core: it stores and searches samples as `codec` bytes and
# never names their producer, the generator (`dataset`); galleries rendered
# from it are built by `enrol`, simulated sensors live in `sim`.
CORE = ["search", "evidence", "bundle", "preprocess", "pipeline", "gallery", "live"]


def check(deps):
    problems = []
    for m, d in sorted(deps.items()):
        for t in sorted(d):
            if LAYER.get(t, -1) > LAYER.get(m, -1):
                problems.append(f"upward: {m} (layer {LAYER.get(m)}) imports {t} (layer {LAYER.get(t)})")
            if m < t and m in deps.get(t, set()):
                problems.append(f"cycle: {m} <-> {t}")
    problems += [f"core imports dataset: {m}" for m in CORE if "dataset" in deps.get(m, set())]
    unplaced = sorted(set(deps) - set(LAYER))
    problems += [f"not in the layer table: {m}" for m in unplaced]
    return problems


def main(argv):
    dot = "--dot" in argv
    checking = "--check" in argv
    args = [a for a in argv if a not in ("--dot", "--check")]
    src = pathlib.Path(args[0] if args else "src")
    deps, dds = edges(src)
    if dot:
        print("digraph layers {")
        for m, d in sorted(deps.items()):
            for t in sorted(d):
                print(f'  "{m}" -> "{t}";')
        print("}")
        return 0
    for m, d in sorted(deps.items(), key=lambda kv: (-LAYER.get(kv[0], 99), kv[0])):
        mark = "  [DDS]" if dds.get(m) else ""
        layer = f"{LAYER[m]}" if m in LAYER else "?"
        print(f"{layer} {m:10} -> {', '.join(sorted(d, key=lambda t: (-LAYER.get(t, 99), t))) or '-'}{mark}")
    if not checking:
        return 0
    problems = check(deps)
    print("\n".join(problems) if problems else "no upward imports, no cycles, no core imports of dataset")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
