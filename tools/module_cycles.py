#!/usr/bin/env python3
"""Import circles between the modules of a crate, from its `use` lines and paths.

    python3 tools/module_cycles.py [CRATE_SRC ...] [--level file|folder] [--max N]

For each crate source folder (default: gauss/src core/src host/src sdk/src), every `.rs` file is
a module (`a/b.rs` and `a/b/mod.rs` are `a::b`). A module depends on another when its text names
it by a path: `crate::x::y`, `super::y`, `self::y` (resolved against the file's own module), or
`pilco_x::` paths are left out (other crates). Test modules (`#[cfg(test)] mod tests` blocks and
`*_tests.rs` files) are left out: a test of a module may use its parent. With `--level folder`
modules are merged into their top-level module (`study::learn` -> `study`), which shows circles
between the crate's parts. Prints every strongly connected component of more than one module
with the edges that close it, and exits 1 if there is one (`--max N` allows N).
"""
import argparse
import os
import re
import sys

ap = argparse.ArgumentParser()
ap.add_argument("src", nargs="*", default=["gauss/src", "core/src", "host/src", "sdk/src"])
ap.add_argument("--level", choices=["file", "folder"], default="file")
ap.add_argument("--max", type=int, default=0, help="components allowed before exiting 1")
a = ap.parse_args()

PATH = re.compile(r"\b(crate|super|self)((?:::[A-Za-z_][A-Za-z0-9_]*)+)")
USE_GROUP = re.compile(r"\buse\s+(crate|super|self)((?:::[A-Za-z_][A-Za-z0-9_]*)*)::\{([^;]*)\};", re.S)


def strip_tests(text):
    """Drop `#[cfg(test)] mod NAME { ... }` blocks (brace-matched) and comments."""
    text = re.sub(r"//[^\n]*", "", text)
    out, i = [], 0
    for m in re.finditer(r"#\[cfg\(test\)\]\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+\w+\s*\{", text):
        if m.start() < i:
            continue
        out.append(text[i:m.start()])
        depth, j = 1, m.end()
        while j < len(text) and depth:
            depth += {"{": 1, "}": -1}.get(text[j], 0)
            j += 1
        i = j
    out.append(text[i:])
    return "".join(out)


def modules(src):
    mods = {}
    for root, _, files in os.walk(src):
        for f in files:
            if not f.endswith(".rs") or f.endswith("_tests.rs"):
                continue
            rel = os.path.relpath(os.path.join(root, f), src)[:-3].split(os.sep)
            if rel[-1] == "mod" or rel == ["lib"] or rel == ["main"]:
                rel = rel[:-1]
            mods[tuple(rel)] = os.path.join(root, f)
    return mods


def resolve(mod, is_dir_mod, head, rest, known):
    """The longest known module a path names, or None."""
    if head == "crate":
        base = ()
    elif head == "self":
        base = mod
    else:  # super: the parent of this module (a mod.rs is its folder's module)
        base = mod[:-1]
    parts = [p for p in rest.split("::") if p]
    while parts and parts[0] == "super":
        base, parts = base[:-1], parts[1:]
    best = None
    for k in range(len(parts), 0, -1):
        cand = base + tuple(parts[:k])
        if cand in known:
            best = cand
            break
    return best


def graph(src):
    known = modules(src)
    edges = {}
    for mod, path in known.items():
        text = strip_tests(open(path, encoding="utf-8").read())
        is_dir = path.endswith("mod.rs")
        deps = set()
        for m in USE_GROUP.finditer(text):
            for item in re.split(r",", m.group(3)):
                item = item.strip().split(" as ")[0].strip()
                first = re.match(r"[A-Za-z_][A-Za-z0-9_]*", item)
                if first:
                    t = resolve(mod, is_dir, m.group(1), m.group(2) + "::" + first.group(0), known)
                    if t:
                        deps.add(t)
        for m in PATH.finditer(text):
            t = resolve(mod, is_dir, m.group(1), m.group(2), known)
            if t:
                deps.add(t)
        edges[mod] = deps
    return edges


def merge(edges):
    out = {}
    for m, ds in edges.items():
        key = m[:1]
        out.setdefault(key, set()).update(d[:1] for d in ds)
    return out


def sccs(edges):
    index, low, stack, on, res, n = {}, {}, [], set(), [], [0]
    sys.setrecursionlimit(10000)

    def visit(v):
        index[v] = low[v] = n[0]
        n[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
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
            res.append(comp)

    for v in list(edges):
        if v not in index:
            visit(v)
    return res


def name(m):
    return "::".join(m) or "(crate root)"


missing = [s for s in a.src if not os.path.isdir(s)]
if missing:
    sys.exit("module_cycles.py: no such source folder: " + ", ".join(missing))
total = 0
for src in a.src:
    edges = graph(src)
    if a.level == "folder":
        edges = merge(edges)
    # a module naming its own children or itself is not a circle
    for m in edges:
        edges[m] = {d for d in edges[m] if d != m and d[: len(m)] != m and m[: len(d)] != d}
    comps = [sorted(c) for c in sccs(edges) if len(c) > 1]
    total += len(comps)
    print(f"{src}: {len(edges)} modules, {len(comps)} circle(s)")
    for c in comps:
        cs = set(c)
        print("  " + ", ".join(name(m) for m in c))
        for m in c:
            for d in sorted(edges[m] & cs):
                print(f"    {name(m)} -> {name(d)}")
sys.exit(1 if total > a.max else 0)
