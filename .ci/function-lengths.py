#!/usr/bin/env python3
"""Fails on a Rust or GLSL function longer than LIMIT lines (issue 30: "no GLSL or Rust
function over 150 lines outside data tables").

A function is counted from its signature's first line to its closing brace (braces in `//`
comments ignored; string literals are not parsed, which no function here needs). Rust: every
`fn`, at any indentation. GLSL: definitions at column 0 (`type name(...)`). The exemptions
below are named with why; an exemption that is no longer needed fails too, so the list stays
true.

usage: python3 .ci/function-lengths.py [DIR...]   (default: src glsl examples benches)
"""
import os
import re
import sys

LIMIT = 150
EXEMPT = {
    # A data table: one entry per stress case, each a few lines of settings.
    ("src/tools/stress.rs", "catalogue"),
}
RUST_FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(unsafe\s+)?(extern\s+\"\w+\"\s+)?fn\s+(\w+)")
GLSL_FN = re.compile(r"^[A-Za-z_]\w*\s+(\w+)\s*\([^;]*$")
KEYWORDS = {"if", "for", "while", "switch", "return", "else"}


def functions(path):
    lines = open(path, encoding="utf-8").read().split("\n")
    rust = path.endswith(".rs")
    for i, line in enumerate(lines):
        m = (RUST_FN if rust else GLSL_FN).match(line)
        if not m:
            continue
        name = m.group(6) if rust else m.group(1)
        if name in KEYWORDS:
            continue
        depth, started = 0, False
        for j in range(i, len(lines)):
            code = lines[j].split("//", 1)[0]
            for ch in code:
                if ch == "{":
                    depth, started = depth + 1, True
                elif ch == "}":
                    depth -= 1
            if not started and ";" in code:
                break  # a declaration (trait method, prototype)
            if started and depth == 0:
                yield name, i + 1, j - i + 1
                break


def main():
    roots = sys.argv[1:] or ["src", "glsl", "examples", "benches"]
    long, seen = [], set()
    for root in roots:
        for d, _, files in os.walk(root):
            for f in sorted(files):
                if not f.endswith((".rs", ".comp", ".glsl", ".vert", ".frag")):
                    continue
                path = os.path.join(d, f)
                for name, line, n in functions(path):
                    if n <= LIMIT:
                        continue
                    if (path, name) in EXEMPT:
                        seen.add((path, name))
                        print(f"{path}:{line}: {name}: {n} lines (exempt)")
                    else:
                        long.append(f"{path}:{line}: {name}: {n} lines (limit {LIMIT})")
    stale = [e for e in EXEMPT if e not in seen and any(e[0].startswith(r) for r in roots)]
    for path, name in stale:
        long.append(f"{path}: {name} is exempt but no longer over {LIMIT} lines: drop it")
    for x in long:
        print(x, file=sys.stderr)
    if long:
        sys.exit(1)
    print(f"no function over {LIMIT} lines outside the exemptions")


if __name__ == "__main__":
    main()
