"""Measure the layers of the project's import graph, in the manner of a dependency-structure review.

    python -m tools.layers        # a table; exit 1 when any count is not 0

- **file circles**: import cycles between modules (static imports, those inside functions, and
  ``importlib.import_module`` targets, ``reliocc.imports``);
- **package loops**: cycles between packages (``reliocc.<sub>``; each top-level module of ``reliocc``, such
  as ``reliocc.errors`` or the facade ``reliocc.api``, on its own; ``corruptions``; ``pipeline``), an
  edge wherever a module of one imports a module of the other;
- **library -> pipeline**: imports of the command line (``pipeline``) from ``reliocc`` or ``corruptions``;
- **corruptions -> reliocc**: the corruptions package must stand alone.
"""

from __future__ import annotations

import sys
from collections import defaultdict

from reliocc.imports import PACKAGES, ROOT, direct_imports, package_modules


def all_modules() -> list[str]:
    return sorted(m for package in PACKAGES for m in package_modules(package, ROOT))


def package_of(module: str) -> str:
    """``reliocc.data.synthetic.world`` -> ``reliocc.data``; ``reliocc.errors`` -> itself; else the top package."""
    parts = module.split(".")
    if parts[0] == "reliocc" and len(parts) > 1:
        return f"reliocc.{parts[1]}"
    return parts[0]


def _cycle(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every elementary cycle's first discovery (one per strongly connected component of size > 1, or a self loop)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            strong(node)
    return found


def measures() -> dict[str, list[str]]:
    modules = all_modules()
    graph = {m: set(direct_imports(m)) for m in modules}
    files = [" <-> ".join(c) for c in _cycle(graph)]
    packages: dict[str, set[str]] = defaultdict(set)
    for source, targets in graph.items():
        for target in targets:
            if package_of(source) != package_of(target):
                packages[package_of(source)].add(package_of(target))
    loops = []
    for component in _cycle(packages):
        edges = sorted(f"{s} -> {t} ({next(m for m in modules if package_of(m) == s and any(package_of(x) == t for x in graph[m]))})"
                       for s in component for t in packages[s] if t in component)
        loops.append("; ".join(edges))
    into_pipeline = sorted(f"{s} -> {t}" for s, targets in graph.items() for t in targets
                           if s.split(".")[0] in ("reliocc", "corruptions") and t.split(".")[0] == "pipeline")
    corruptions_out = sorted(f"{s} -> {t}" for s, targets in graph.items() for t in targets
                             if s.split(".")[0] == "corruptions" and t.split(".")[0] != "corruptions")
    return {"file circles": files, "package loops": loops, "library -> pipeline": into_pipeline,
            "corruptions -> reliocc/pipeline": corruptions_out}


def main() -> int:
    results = measures()
    width = max(len(k) for k in results)
    print(f"{'measure':<{width}}  count  first")
    for name, found in results.items():
        print(f"{name:<{width}}  {len(found):>5}  {found[0] if found else '-'}")
    print(f"modules: {len(all_modules())}")
    return 1 if any(results.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
