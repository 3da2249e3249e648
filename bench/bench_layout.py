"""The package's layout figures (never a test): import circles between its
modules (top-level imports, and all imports), model names outside
``models/`` (test_models.py asserts there are none), the classes over 300
lines and the functions of cyclomatic complexity over 20 (radon, when it is
installed).  Writes bench/results_layout.json.

    python bench/bench_layout.py
"""
from __future__ import annotations

import ast
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKG = os.path.join(ROOT, "fracdamp_ros")
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results_layout.json")


def modules():
    for dirpath, _dirs, files in os.walk(PKG):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(dirpath, f)
                rel = os.path.relpath(path, ROOT)[:-3].replace(os.sep, ".")
                yield (rel[:-9] if rel.endswith(".__init__") else rel), path


def _resolve(mod: str, is_pkg: bool, node: ast.ImportFrom) -> list:
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    if node.level:
        base = base[:len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    return [target] + [f"{target}.{a.name}" for a in node.names]


def graph(top_level_only: bool) -> dict:
    mods = dict(modules())
    g = {m: set() for m in mods}
    for m, path in mods.items():
        tree = ast.parse(open(path).read())
        nodes = tree.body if top_level_only else list(ast.walk(tree))
        for n in nodes:
            if isinstance(n, ast.ImportFrom):
                names = _resolve(m, path.endswith("__init__.py"), n)
            elif isinstance(n, ast.Import):
                names = [a.name for a in n.names]
            else:
                continue
            g[m] |= {t for t in names if t in mods and t != m}
    return g


def circles(g: dict) -> list:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g[v]:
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
    sys.setrecursionlimit(10000)
    for v in g:
        if v not in index:
            visit(v)
    return out


def big_classes(limit=300) -> list:
    out = []
    for m, path in modules():
        for n in ast.walk(ast.parse(open(path).read())):
            if isinstance(n, ast.ClassDef) and n.end_lineno - n.lineno + 1 > limit:
                out.append({"class": f"{m}.{n.name}", "lines": n.end_lineno - n.lineno + 1})
    return sorted(out, key=lambda c: -c["lines"])


def complex_functions(limit=20):
    try:
        from radon.complexity import cc_visit
    except ImportError:
        return None
    out = []
    for m, path in modules():
        for b in cc_visit(open(path).read()):
            if b.complexity > limit:
                out.append({"function": f"{m}.{b.fullname}", "complexity": b.complexity})
    return sorted(out, key=lambda f: -f["complexity"])


def main():
    from fracdamp_ros.models import BUILTIN
    names = []
    for m, path in modules():
        if ".models" in m:
            continue
        tree = ast.parse(open(path).read())
        node_names = {id(c.args[0]) for c in ast.walk(tree) if isinstance(c, ast.Call)
                      and isinstance(c.func, ast.Attribute) and c.func.attr == "__init__" and c.args}
        names += [f"{m}:{c.lineno}" for c in ast.walk(tree) if isinstance(c, ast.Constant)
                  and isinstance(c.value, str) and c.value in BUILTIN and id(c) not in node_names]
    res = {"import_circles_top_level": circles(graph(True)), "import_circles_all": circles(graph(False)),
           "model_names_outside_models": names, "classes_over_300_lines": big_classes(),
           "functions_over_cc_20": complex_functions()}
    print(json.dumps(res, indent=1))
    with open(OUT, "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    sys.path.insert(0, ROOT)
    main()
