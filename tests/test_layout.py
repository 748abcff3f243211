"""The package's layout: layers import only downward, no module cycles, no private imports.

The allowed directions are the table of docs/develop.md ("Layout"). Imports are read from the
sources (ast), including the ones inside functions, so a lazy import cannot hide a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).parents[1] / "src" / "comshift"

#: Layer of each top-level module or package, and the layers it may import (``text``, the
#: escaping of echoed names, is a leaf below ``errors``: it imports nothing of comshift).
ALLOWED = {
    "jit": set(), "rows": set(), "text": set(), "errors": {"text"},
    "params": {"errors", "text"},
    "monitor": {"params", "errors", "text"},
    "model": {"params", "jit", "rows", "errors", "text"},
    "control": {"params", "model", "jit", "rows", "errors", "text"},
    "scenarios": {"params", "errors", "text"},
    "estimation": {"params", "model", "jit", "rows", "errors", "text"},
    "analysis": {"params", "model", "control", "scenarios", "estimation", "monitor", "sim", "jit",
                 "rows", "errors", "text"},
    "sim": {"params", "model", "control", "scenarios", "estimation", "monitor", "jit", "rows",
            "errors", "text"},
    "sweep": {"params", "model", "control", "scenarios", "estimation", "monitor", "sim",
              "analysis", "jit", "rows", "errors", "text"},
    "report": {"params", "model", "control", "scenarios", "estimation", "monitor", "sim",
               "analysis", "sweep", "jit", "rows", "errors", "text"},
    "flight": {"params", "model", "control", "scenarios", "estimation", "monitor", "sim",
               "analysis", "jit", "rows", "errors", "text"},
    "testing": {"params", "model", "control", "scenarios", "estimation", "monitor", "sim",
                "analysis", "flight", "jit", "rows", "errors", "text"},
    "envs": {"params", "model", "control", "scenarios", "estimation", "monitor", "sim", "sweep",
             "jit", "rows", "errors", "text"},
    "bench": {"params", "model", "control", "scenarios", "monitor", "sim", "envs", "jit", "rows",
              "errors", "text"},
}


def modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def imports(path: Path, name: str) -> list[tuple[str, list[str]]]:
    """(imported module, imported names) of every import statement in a file."""
    tree = ast.parse(path.read_text())
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            out.append((base, [a.name for a in node.names]))
    return out


def graph() -> dict[str, set[str]]:
    mods = modules()
    g: dict[str, set[str]] = {m: set() for m in mods}
    for m, path in mods.items():
        for target, names in imports(path, m):
            if not target.startswith("comshift"):
                continue
            for n in names or [""]:
                full = f"{target}.{n}" if n else target
                g[m].add(full if full in mods else target)
    return g


def layer(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_layers_import_only_downward():
    bad = []
    for m, targets in graph().items():
        lm = layer(m)
        if lm in ("__init__", "__main__", "cli"):
            continue
        for t in targets:
            lt = layer(t)
            if lt not in (lm, "__init__") and lt not in ALLOWED[lm]:
                bad.append(f"{m} imports {t}")
    assert not bad, bad


def test_no_module_cycles():
    g = {m: {t for t in ts if t in modules() and t != "comshift"} for m, ts in graph().items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles = []

    def strong(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g[v]:
            if w not in index:
                strong(w)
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
                cycles.append(sorted(comp))

    for v in g:
        if v not in index:
            strong(v)
    assert not cycles, cycles


def test_no_private_names_imported_from_other_modules():
    bad = []
    for m, path in modules().items():
        for target, names in imports(path, m):
            if target.startswith("comshift") and target != m:
                bad += [f"{m}: from {target} import {n}" for n in names if n.startswith("_")
                        and not n.startswith("__")]
    assert not bad, bad
