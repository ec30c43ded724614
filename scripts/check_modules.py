#!/usr/bin/env python3
"""Fails when a crate's modules import each other in a cycle (file by file, and by top-level
module): the tree is to read as the pipeline, each stage using only those before it.

Usage: check_modules.py CRATE_SRC...   (e.g. engine/src src drivers/src viewer/src)"""

import os
import re
import sys


def module_path(root, path):
    parts = os.path.relpath(path, root)[:-3].split(os.sep)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return "::".join(parts)


def test_free(source):
    """The source without its `#[cfg(test)]` modules (tests may use anything)."""
    return re.sub(r"#\[cfg\(test\)\]\s*mod \w+\s*\{.*", "", source, flags=re.S)


def imports(root):
    files = [os.path.join(d, f) for d, _, fs in os.walk(root) for f in fs if f.endswith(".rs")]
    modules = {module_path(root, f): f for f in files}

    def resolve(here, path):
        parts = path.split("::")
        if parts[0] == "crate":
            base, parts = [], parts[1:]
        else:
            base = here.split("::") if here else []
            while parts and parts[0] in ("super", "self"):
                if parts[0] == "super":
                    base = base[:-1]
                parts = parts[1:]
        found = None
        for i in range(len(parts) + 1):
            candidate = "::".join(base + parts[:i])
            if candidate in modules:
                found = candidate
        return found

    edges = {m: set() for m in modules}
    for here, path in modules.items():
        source = test_free(open(path, encoding="utf-8").read())
        names = re.findall(r"\b((?:crate|super|self)(?:::\w+)+)", source)
        for base, inner in re.findall(r"\b((?:crate|super)(?:::\w+)*)::\{([^}]*)\}", source):
            names += [base + "::" + n for n in re.findall(r"\b(\w+)\b", inner)]
        for name in names:
            target = resolve(here, name)
            # A module's own parent and children are its own (a parent dispatches to its children).
            if target is None or target == here or here.startswith(target + "::") or target.startswith(here + "::"):
                continue
            edges[here].add(target)
    return edges


def cycles(edges):
    index, low, stack, on_stack, found, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(10000)
    for v in list(edges):
        if v not in index:
            visit(v)
    return found


def main(roots):
    bad = False
    for root in roots:
        edges = imports(root)
        top = {}
        for a, targets in edges.items():
            for b in targets:
                ta, tb = a.split("::")[0], b.split("::")[0]
                if ta != tb:
                    top.setdefault(ta, set()).add(tb)
        for level, graph in (("files", edges), ("top-level modules", top)):
            for component in cycles(graph):
                print(f"{root}: a cycle between {level}: {', '.join(component)}")
                bad = True
    if bad:
        sys.exit(1)
    print(f"no module cycles in {', '.join(roots)}")


if __name__ == "__main__":
    main(sys.argv[1:])
