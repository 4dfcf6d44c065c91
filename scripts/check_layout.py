#!/usr/bin/env python3
"""Checks the layout the architecture states (ARCHITECTURE.md): no module circles within a
crate, and no source file over 800 lines without its reason at its top.

Circles: a crate's top-level modules must not depend on each other in a circle.

A module depends on another of its crate when its files name it: `crate::other` in a `use`
line or a path (doc comments and `//` comments are ignored). Child modules count as their
top-level module; a crate root (lib.rs) is not a module of its own. Prints each crate's module
order (dependencies first) or the circles found, and exits 1 on a circle.

Size: a Rust or Python source file over 800 lines says why in its first 40 lines, on a line
that starts (after the comment marker) with "Long because:".

    python3 scripts/check_layout.py [crates/.../src ...]
"""
from __future__ import annotations

import pathlib
import re
import sys

PATH = re.compile(r"\bcrate::([a-z_][a-z0-9_]*)")
# `use crate::{a, b::c}`: every name at the top of the braces.
BRACED = re.compile(r"\buse\s+crate::\{([^;]*)\};", re.S)


def strip_comments(text: str) -> str:
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    # String literals could hold `crate::`; they are rare here but cheap to drop.
    return re.sub(r'"(?:[^"\\\n]|\\.)*"', '""', text)


def top_level(src: pathlib.Path, f: pathlib.Path) -> str | None:
    rel = f.relative_to(src)
    if rel.parts == ("lib.rs",) or rel.parts == ("main.rs",):
        return None
    return rel.parts[0].removesuffix(".rs")


def braced_names(body: str) -> list[str]:
    names, depth, cur = [], 0, ""
    for ch in body:
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        elif ch == "," and depth == 0:
            names.append(cur)
            cur = ""
            continue
        if depth == 0:
            cur += ch
    names.append(cur)
    return [n.strip().split("::")[0] for n in names if n.strip()]


def graph(src: pathlib.Path) -> dict[str, set[str]]:
    mods = {top_level(src, f) for f in src.rglob("*.rs")} - {None}
    g: dict[str, set[str]] = {m: set() for m in mods}
    for f in src.rglob("*.rs"):
        m = top_level(src, f)
        if m is None:
            continue
        text = strip_comments(f.read_text())
        named = set(PATH.findall(text))
        for body in BRACED.findall(text):
            named.update(braced_names(body))
        g[m].update(n for n in named if n in mods and n != m)
    return g


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


MAX_LINES = 800
REASON = re.compile(r"^\s*(//[/!]?|#)\s*Long because:")


def long_files(root: pathlib.Path) -> list[tuple[pathlib.Path, int]]:
    """Source files over `MAX_LINES` lines without their reason at the top."""
    out = []
    for f in sorted(root.rglob("*")):
        if f.suffix not in (".rs", ".py", ".pyi") or any(
            part in ("target", ".venv", "node_modules") or part.startswith(".")
            for part in f.relative_to(root).parts
        ):
            continue
        lines = f.read_text(errors="replace").split("\n")
        if len(lines) > MAX_LINES and not any(REASON.match(l) for l in lines[:40]):
            out.append((f.relative_to(root), len(lines)))
    return out


def main() -> int:
    root = pathlib.Path(__file__).resolve().parent.parent
    dirs = [pathlib.Path(a) for a in sys.argv[1:]] or sorted(
        [root / "src"] + [p / "src" for p in (root / "crates").iterdir() if (p / "src").is_dir()]
    )
    bad = 0
    for src in dirs:
        g = graph(src)
        found = cycles(g)
        name = "aps (root)" if src.parent == root else src.parent.name
        if found:
            bad += 1
            for comp in found:
                edges = [f"{a} -> {b}" for a in comp for b in sorted(g[a]) if b in comp]
                print(f"{name}: modules in a circle: {', '.join(comp)} ({'; '.join(edges)})")
        else:
            print(f"{name}: no module circles ({len(g)} modules)")
    sys.stdout.flush()
    if bad:
        print("break each circle: move what both sides need into a module of its own", file=sys.stderr)
    if not sys.argv[1:]:
        for f, n in long_files(root):
            bad += 1
            print(f"{f}: {n} lines; split it by job, or say why at its top (`// Long because: ...`)")
        if not bad:
            print(f"no source file over {MAX_LINES} lines without its reason")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
