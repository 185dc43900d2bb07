#!/usr/bin/env python3
"""The generated part of docs/architecture.md: the module layers (from
scripts/module_deps.py) and the line counts of every top-level module, so the
document cannot drift from the code. It rewrites the block between the
`<!-- generated: scripts/architecture.py -->` and `<!-- end generated -->`
markers; `--check` only says whether the block is current (exit status 1 if not).
Usage: python3 scripts/architecture.py [--check] [DOC]
"""
import pathlib
import re
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import module_deps  # noqa: E402

BEGIN = "<!-- generated: scripts/architecture.py -->"
END = "<!-- end generated -->"


def line_counts(src: pathlib.Path):
    """(module, files, lines, lines of the DDS-importing files) per top-level module."""
    out = {}
    for f in sorted(src.rglob("*.rs")):
        m = module_deps.top_module(src, f)
        n = len(f.read_text().splitlines())
        files, lines, dds = out.get(m, (0, 0, 0))
        uses_dds = bool(re.search(r"\b(ros2_client|rustdds)\b", module_deps.strip_comments(f.read_text())))
        out[m] = (files + 1, lines + n, dds + (n if uses_dds else 0))
    return out


def block(src: pathlib.Path) -> str:
    deps, dds = module_deps.edges(src)
    counts = line_counts(src)
    order = sorted(deps, key=lambda m: (-module_deps.LAYER.get(m, 99), m))
    rows = ["```"]
    for m in order:
        mark = " [DDS]" if dds.get(m) else ""
        targets = ", ".join(sorted(deps[m], key=lambda t: (-module_deps.LAYER.get(t, 99), t))) or "-"
        rows.append(f"{module_deps.LAYER.get(m, '?')}  {m:<10} -> {targets}{mark}")
    rows.append("```")
    rows += ["", "| module | layer | files | lines | of which in files that import ros2-client or rustdds |", "|---|---|---|---|---|"]
    total = [0, 0, 0]
    for m in order + [m for m in sorted(counts) if m not in deps]:
        files, lines, d = counts[m]
        total = [total[0] + files, total[1] + lines, total[2] + d]
        rows.append(f"| `{m}` | {module_deps.LAYER.get(m, '-')} | {files} | {lines:,} | {d:,} |")
    rows.append(f"| all of `src/` | | {total[0]} | {total[1]:,} | {total[2]:,} |")
    return "\n".join(rows)


def main(argv):
    checking = "--check" in argv
    args = [a for a in argv if a != "--check"]
    doc = pathlib.Path(args[0] if args else "docs/architecture.md")
    text = doc.read_text()
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < i:
        print(f"{doc}: no {BEGIN} ... {END} block")
        return 1
    new = text[: i + len(BEGIN)] + "\n" + block(pathlib.Path("src")) + "\n" + text[j:]
    if checking:
        if new != text:
            print(f"{doc}: the generated block is stale; run python3 scripts/architecture.py")
            return 1
        print(f"{doc}: the generated block is current")
        return 0
    doc.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
