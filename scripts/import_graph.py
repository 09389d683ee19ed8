"""The package's import graph: every import of a ``taichi_mps`` module by another, function-local ones
included (an import put inside a function to dodge a circle is still an edge), its circles, and the
imports that point up the layers.

    python scripts/import_graph.py                      # the whole package: circles and upward imports
    python scripts/import_graph.py taichi_mps.studies.sweep --edges   # one part, its edges listed

Layers, lowest first: the leaves at the package's top (``backend``, ``theory``: no import of the
package), solvers, core, output (scenes beside it: they may use core and output), studies; the other
modules of the package's top (the ``python -m`` entry points) stand above all, and the package itself
(``import taichi_mps as tm``: what it re-exports) in the highest layer it imports from. Exit code 1
when a circle or an upward import is found.
"""

import ast
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LEAVES = ("backend", "theory")
LAYERS = {**dict.fromkeys(LEAVES, 0), "solvers": 1, "core": 2, "output": 3, "scenes": 3, "studies": 4, "top": 5}
MAY_USE = {"scenes": {*LEAVES, "core", "output", "scenes"}}  # beside output, not above it


def modules(package="taichi_mps"):
    """{module name: file path} of every module of the package."""
    out = {}
    base = os.path.join(ROOT, *package.split("."))
    for folder, _, files in os.walk(base):
        for f in files:
            if f.endswith(".py"):
                rel = os.path.relpath(os.path.join(folder, f), ROOT)[:-3].replace(os.sep, ".")
                out[rel[: -len(".__init__")] if rel.endswith(".__init__") else rel] = os.path.join(folder, f)
    return out


def imports(name, path, known):
    """The package's modules that module ``name`` imports (a name of a package's module taken as that module)."""
    tree = ast.parse(open(path, encoding="utf-8").read())
    is_pkg = path.endswith("__init__.py")
    here = name if is_pkg else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def circles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def layer(name, known):
    """The layer of a module: its folder under the package, a leaf, or "top" (an entry point)."""
    parts = name.split(".")
    if len(parts) == 1:  # the package's facade: as high as what it re-exports
        return max((layer(t, known) for t in known.get(name, ()) if t != name), key=LAYERS.get, default="top")
    if parts[1] in LEAVES and len(parts) == 2:
        return parts[1]
    return parts[1] if f"{parts[0]}.{parts[1]}" in known and len(parts) > 2 or parts[1] in LAYERS else "top"


def upward(graph):
    """(importer, imported) pairs where a lower layer imports a higher one."""
    bad = []
    for a, targets in graph.items():
        la = layer(a, graph)
        for b in targets:
            lb = layer(b, graph)
            if lb == la:
                continue
            allowed = MAY_USE.get(la)
            if (allowed is not None and lb not in allowed) or (
                allowed is None and LAYERS.get(lb, 0) > LAYERS.get(la, 0)
            ):
                bad.append((a, b))
    return sorted(bad)


def main(argv=None):
    args = list(sys.argv[1:] if argv is None else argv)
    show = "--edges" in args
    args = [a for a in args if a != "--edges"]
    part = args[0] if args else "taichi_mps"
    known = modules()
    graph = {n: imports(n, p, known) for n, p in known.items()}
    inside = {n: {t for t in ts if t == part or t.startswith(part + ".")} for n, ts in graph.items()}
    inside = {n: ts for n, ts in inside.items() if n == part or n.startswith(part + ".")}
    if show:
        for n in sorted(inside):
            print(f"{n} -> {', '.join(sorted(inside[n])) or '(none)'}")
    found = circles(inside)
    bad = [(a, b) for a, b in upward(graph) if a == part or a.startswith(part + ".")]
    for c in found:
        print("circle: " + " <-> ".join(c))
    for a, b in bad:
        print(f"upward: {a} imports {b}")
    print(f"{part}: {len(inside)} modules, {len(found)} circles, {len(bad)} upward imports")
    return 1 if found or bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
