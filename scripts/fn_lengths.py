#!/usr/bin/env python3
"""Lists Rust functions longer than a limit (default 80 lines, signature to
closing brace), for `src/`, `tests/`, `benches/` and `examples/` by default.
Exit status 1 if any is found.
Usage: python3 scripts/fn_lengths.py [--limit N] [--all] [PATH...]
(--all prints every function's length, longest first.)
"""
import pathlib
import re
import sys

FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+\"[^\"]*\"\s+)?fn\s+([A-Za-z0-9_]+)")


def strip(line: str, state: dict) -> str:
    """The line without comments, string and char literals (tracks /* */ and strings across lines)."""
    out, i = [], 0
    while i < len(line):
        c = line[i]
        if state["block"]:
            if line.startswith("*/", i):
                state["block"] = False
                i += 2
            else:
                i += 1
            continue
        if state["str"]:
            if c == "\\":
                i += 2
                continue
            if c == '"':
                state["str"] = False
            i += 1
            continue
        if line.startswith("//", i):
            break
        if line.startswith("/*", i):
            state["block"] = True
            i += 2
            continue
        m = re.match(r'r(#*)"', line[i:])
        if m and (i == 0 or not (line[i - 1].isalnum() or line[i - 1] == "_")):
            end = '"' + m.group(1)
            j = line.find(end, i + len(m.group(0)))
            i = len(line) if j < 0 else j + len(end)
            continue
        if c == '"':
            state["str"] = True
            i += 1
            continue
        if c == "'":
            m = re.match(r"'(\\.|[^\\'])'", line[i:]) or re.match(r"'\\u\{[0-9a-fA-F]+\}'", line[i:])
            if m:
                i += len(m.group(0))
                continue
        out.append(c)
        i += 1
    return "".join(out)


def functions(path: pathlib.Path):
    lines = path.read_text().splitlines()
    state = {"block": False, "str": False}
    code = [strip(l, state) for l in lines]
    for start, text in enumerate(code):
        m = FN.match(text)
        if not m:
            continue
        depth, opened = 0, False
        for end in range(start, len(code)):
            for ch in code[end]:
                if ch == "{":
                    depth += 1
                    opened = True
                elif ch == "}":
                    depth -= 1
                elif ch == ";" and not opened and depth == 0:
                    break  # a declaration without a body
            else:
                if opened and depth == 0:
                    yield m.group(7), start + 1, end - start + 1
                    break
                continue
            break


def main(argv):
    limit, show_all, paths = 80, False, []
    it = iter(argv)
    for a in it:
        if a == "--limit":
            limit = int(next(it))
        elif a == "--all":
            show_all = True
        else:
            paths.append(pathlib.Path(a))
    files = []
    for p in paths or [pathlib.Path(d) for d in ("src", "tests", "benches", "examples") if pathlib.Path(d).is_dir()]:
        files += sorted(p.rglob("*.rs")) if p.is_dir() else [p]
    found = sorted(((n, f, name, line) for f in files for name, line, n in functions(f)), reverse=True)
    long = [x for x in found if x[0] > limit]
    for n, f, name, line in found if show_all else long:
        print(f"{n:5} {f}:{line} {name}")
    if not show_all:
        print(f"{len(long)} functions over {limit} lines in {len(files)} files")
    return 1 if long else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
