#!/usr/bin/env python3
"""The house's structure, checked (`make test` runs it; ARCHITECTURE.md, "Rules"):

* no import circle between the modules of a crate: an edge from each module to every module its
  non-test code names (`crate::a::b`, `super::x`, a child it declares and names), each name
  resolved to the module that defines it; the strongly connected components must be single;
* no non-test source file over MAX_LINES lines (a file's `#[cfg(test)] mod tests` and the
  crates' `tests/` folders do not count).

Functions over 80 lines are clippy's (`too_many_lines`, clippy.toml), with a reason beside each
`allow`. Exits 1 naming each offence."""
import os
import re
import sys

MAX_LINES = 700
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def modules(src):
    """Module path (tuple) -> file, for a crate's `src` (binaries and test files left out)."""
    mods = {}
    for dirpath, _, files in os.walk(src):
        for f in files:
            if not f.endswith(".rs"):
                continue
            rel = os.path.relpath(os.path.join(dirpath, f), src)[:-3].split(os.sep)
            if rel[-1] == "mod":
                rel = rel[:-1]
            if rel in (["lib"], ["main"]):
                rel = []
            if (rel and rel[0] == "bin") or (rel and rel[-1] == "tests"):
                continue
            mods[tuple(rel)] = os.path.join(dirpath, f)
    return mods


def non_test_text(path):
    """The file up to its `#[cfg(test)] mod tests`."""
    text = open(path, encoding="utf-8").read()
    cut = text.find("#[cfg(test)]\nmod tests")
    return text[:cut] if cut >= 0 else text


def non_test_code(path):
    """The non-test code without comments, visibilities made plain (`pub(super)` names no module)."""
    lines = [l for l in non_test_text(path).split("\n") if not l.strip().startswith("//")]
    return "\n".join(lines).replace("pub(super)", "pub").replace("pub(crate)", "pub")


def edges_of(mods):
    def resolve(parts):
        for k in range(len(parts), 0, -1):
            if tuple(parts[:k]) in mods:
                return tuple(parts[:k])
        return None

    edges = {m: set() for m in mods}
    for m, path in mods.items():
        code = non_test_code(path)
        for hit in re.finditer(r"\bcrate\b((?:::" + IDENT + r")+)", code):
            target = resolve(hit.group(1).strip(":").split("::"))
            if target is not None and target != m:
                edges[m].add(target)
        for hit in re.finditer(r"\bsuper\b((?:::" + IDENT + r")*)", code):
            base = list(m[:-1])
            parts = [p for p in hit.group(1).split("::") if p]
            target = resolve(base + parts) or (tuple(base) if tuple(base) in mods else None)
            if target is not None and target != m:
                edges[m].add(target)
        for child in re.findall(r"^\s*(?:pub(?:\([a-z]+\))?\s+)?mod (" + IDENT + r");", code, re.M):
            if m + (child,) in mods and re.search(r"(?<!::)\b" + child + r"::", code):
                edges[m].add(m + (child,))
    return edges


def circles(edges):
    """Tarjan's strongly connected components of more than one module."""
    index, low, stack, on, found, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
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
                found.append(comp)

    sys.setrecursionlimit(10000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def main():
    problems = []
    crates = sorted(
        d for d in os.listdir(ROOT) if os.path.isfile(os.path.join(ROOT, d, "Cargo.toml")) and os.path.isdir(os.path.join(ROOT, d, "src"))
    )
    for crate in crates:
        mods = modules(os.path.join(ROOT, crate, "src"))
        for comp in circles(edges_of(mods)):
            names = " <-> ".join("::".join(m) or "lib" for m in sorted(comp))
            problems.append(f"{crate}: import circle {names}")
        for path in mods.values():
            n = non_test_text(path).rstrip("\n").count("\n") + 1
            if n > MAX_LINES:
                problems.append(f"{os.path.relpath(path, ROOT)}: {n} non-test lines (at most {MAX_LINES}): split it")
    for p in problems:
        print(f"check_structure: {p}")
    if problems:
        return 1
    print(f"check_structure: {len(crates)} crates, no import circle, no non-test file over {MAX_LINES} lines")
    return 0


if __name__ == "__main__":
    sys.exit(main())
