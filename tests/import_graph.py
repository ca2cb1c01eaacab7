"""The project's static import graph: which project files a module reaches (all ``import``
statements, those inside functions too), for the DVC deps test and the no-cycle test."""

from __future__ import annotations

import ast
import functools
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("reliocc", "corruptions", "pipeline")


def module_path(name: str) -> Path | None:
    """The file of project module ``name`` (a package's ``__init__.py``), or None when not ours."""
    if name.split(".")[0] not in PACKAGES:
        return None
    base = ROOT.joinpath(*name.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@functools.lru_cache(maxsize=None)
def direct_imports(name: str) -> frozenset[str]:
    """Project modules that module ``name`` imports anywhere in its file."""
    path = module_path(name)
    if path is None:
        return frozenset()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            for alias in node.names:  # ``from pkg import sub`` imports pkg.sub; ``from pkg import name`` pkg itself
                sub = f"{source}.{alias.name}"
                found.add(sub if module_path(sub) is not None else source)
    found.discard(name)
    return frozenset(m for m in found if module_path(m) is not None)


def parents(name: str) -> list[str]:
    """The packages whose ``__init__`` runs before module ``name`` (``a.b.c`` -> ``a``, ``a.b``)."""
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def reached_files(entries: list[str]) -> set[Path]:
    """Every project file that importing ``entries`` can execute (imports and parent packages)."""
    seen: set[str] = set()
    todo = list(entries)
    while todo:
        name = todo.pop()
        if name in seen or module_path(name) is None:
            continue
        seen.add(name)
        todo.extend(direct_imports(name))
        todo.extend(parents(name))
    return {module_path(m) for m in seen}  # type: ignore[misc]


def all_modules() -> list[str]:
    return sorted(module_name(p) for package in PACKAGES for p in (ROOT / package).rglob("*.py"))


def find_cycle(modules: list[str]) -> list[str] | None:
    """One import cycle among ``modules`` (edges: direct imports, not parent packages), or None."""
    graph = {m: sorted(direct_imports(m)) for m in modules}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in graph.get(node, ()):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if state.get(nxt) is None:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = 2
        return None

    for module in modules:
        if state.get(module) is None:
            cycle = visit(module)
            if cycle:
                return cycle
    return None
