#!/usr/bin/env python3
"""Module layers of src/ from the code's real `use` lines and `crate::` paths.

Prints one line per top-level module of the library (`src/<module>/` or
`src/<module>.rs`): the other top-level modules it refers to through
`crate::<module>` (or `vat_cmr::<module>` from the binary's `cli`; in `use` lines or inline paths), and whether it imports
ros2_client or rustdds. `--dot` prints a Graphviz graph instead.
Usage: python3 scripts/module_deps.py [--dot] [SRC_DIR]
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


def main(argv):
    dot = "--dot" in argv
    args = [a for a in argv if a != "--dot"]
    src = pathlib.Path(args[0] if args else "src")
    deps, dds = edges(src)
    if dot:
        print("digraph layers {")
        for m, d in sorted(deps.items()):
            for t in sorted(d):
                print(f'  "{m}" -> "{t}";')
        print("}")
        return 0
    for m, d in sorted(deps.items()):
        mark = "  [DDS]" if dds.get(m) else ""
        print(f"{m:10} -> {', '.join(sorted(d)) or '-'}{mark}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
