"""The project's static import graph: which of its files a module can execute.

Every ``import`` statement counts, those inside functions too, plus ``importlib.import_module``
with a literal name; with a name built from a literal prefix (``f"corruptions.{name}"``) it reaches
every module of the named package, with a name from elsewhere (``_LAZY[name]``) every project module
whose name the file spells as a string. Importing a module also runs its parent
packages' ``__init__``. The graph over-approximates what a run executes, so code that a module
reaches can never change without the module's dependents knowing.

Used by the evaluation's fingerprint (``reliocc.engine.condition``: the code evaluation reaches),
and by the developer tools that write and check the DVC stages' code deps and the layers
(``tools/``).
"""

from __future__ import annotations

import ast
import functools
from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
"""The folder holding the project's packages."""
PACKAGES = ("reliocc", "corruptions", "pipeline")


def module_path(name: str, root: Path = ROOT, packages: tuple[str, ...] = PACKAGES) -> Path | None:
    """The file of project module ``name`` (a package's ``__init__.py``), or None when not ours."""
    if not name or name.split(".")[0] not in packages:
        return None
    base = root.joinpath(*name.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def package_modules(package: str, root: Path = ROOT) -> list[str]:
    """Every module of a package (its ``__init__`` and everything below it)."""
    folder = root.joinpath(*package.split("."))
    return sorted(module_name(p, root) for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


def _dynamic_target(call: ast.Call) -> tuple[str, bool] | None:
    """``importlib.import_module(X)``: (the literal name, False), (the literal prefix of a built name, True),
    or ("", True) for a name from elsewhere (a table of names: every module name the file spells)."""
    func = call.func
    named = (isinstance(func, ast.Attribute) and func.attr == "import_module") or (
        isinstance(func, ast.Name) and func.id == "import_module")
    if not named or not call.args:
        return None
    arg = call.args[0]
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return arg.value, False
    if isinstance(arg, ast.JoinedStr) and arg.values and isinstance(arg.values[0], ast.Constant):
        return str(arg.values[0].value).rstrip("."), True
    if isinstance(arg, ast.BinOp) and isinstance(arg.left, ast.Constant) and isinstance(arg.left.value, str):
        return arg.left.value.rstrip("."), True
    return "", True


@functools.lru_cache(maxsize=None)
def direct_imports(name: str, root: Path = ROOT, packages: tuple[str, ...] = PACKAGES, *,
                   built: bool = True) -> frozenset[str]:
    """Project modules that module ``name`` imports anywhere in its file: static imports, literal importlib
    targets and (``built``) every module of a package whose modules it imports by a built name."""
    path = module_path(name, root, packages)
    if path is None:
        return frozenset()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    tree = ast.parse(path.read_text(), str(path))
    spelled = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
               and module_path(n.value, root, packages) is not None}
    for node in ast.walk(tree):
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
                found.add(sub if module_path(sub, root, packages) is not None else source)
        elif isinstance(node, ast.Call):
            target = _dynamic_target(node)
            if target is not None:
                target_name, prefix = target
                if prefix and built and not target_name:
                    found.update(spelled)
                elif prefix and built and module_path(target_name, root, packages) is not None:
                    found.update(package_modules(target_name, root))
                elif not prefix:
                    found.add(target_name)
    found.discard(name)
    return frozenset(m for m in found if module_path(m, root, packages) is not None)


def parents(name: str) -> list[str]:
    """The packages whose ``__init__`` runs before module ``name`` (``a.b.c`` -> ``a``, ``a.b``)."""
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _module_level(body: list[ast.stmt]) -> list[ast.stmt]:
    """The statements that run when a module is imported: its body, less functions, classes' methods
    and ``if TYPE_CHECKING:`` blocks (the branches of other ``if``/``try`` statements included)."""
    out: list[ast.stmt] = []
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            out.extend(_module_level(node.orelse))
        elif isinstance(node, (ast.If, ast.For, ast.While, ast.With)):
            out.extend(_module_level(node.body) + _module_level(getattr(node, "orelse", [])))
        elif isinstance(node, ast.Try):
            out.extend(_module_level(node.body) + _module_level(node.orelse) + _module_level(node.finalbody)
                       + [s for handler in node.handlers for s in _module_level(handler.body)])
        else:
            out.append(node)
    return out


@functools.lru_cache(maxsize=None)
def import_time_imports(name: str, root: Path = ROOT, packages: tuple[str, ...] = PACKAGES) -> frozenset[str]:
    """Project modules that importing ``name`` runs at once (its module-level import statements): what a
    package's ``__init__`` executes when it runs only as the parent of a submodule being imported."""
    path = module_path(name, root, packages)
    if path is None:
        return frozenset()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in _module_level(ast.parse(path.read_text(), str(path)).body):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            source = (".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([node.module] if node.module else []))
                      if node.level else node.module or "")
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                found.add(sub if module_path(sub, root, packages) is not None else source)
    found.discard(name)
    return frozenset(m for m in found if module_path(m, root, packages) is not None)


def reached_modules(entries: Iterable[str], root: Path = ROOT, packages: tuple[str, ...] = PACKAGES, *,
                    built: bool = True) -> set[str]:
    """Every project module that importing ``entries`` can execute (without ``built``, leaving out the
    modules reached only through imports by a built name).

    A module imported by name is reached whole (every import in it, those inside functions too); a
    package that only runs as the parent of a submodule runs its module-level code alone, so the
    lazy imports of a package ``__init__`` (``__getattr__``) count only for code that imports the
    package itself (``import corruptions``, ``from corruptions import sample``).
    """
    whole: set[str] = set()
    parent_only: set[str] = set()
    todo = [(name, True) for name in entries]
    while todo:
        name, full = todo.pop()
        if module_path(name, root, packages) is None or name in whole or (not full and name in parent_only):
            continue
        (whole if full else parent_only).add(name)
        imported = direct_imports(name, root, packages, built=built) if full else import_time_imports(name, root, packages)
        todo.extend((m, True) for m in imported)
        todo.extend((p, False) for p in parents(name))
    return whole | parent_only


def reached_files(entries: Iterable[str], root: Path = ROOT, packages: tuple[str, ...] = PACKAGES, *,
                  built: bool = True) -> set[Path]:
    """The files of :func:`reached_modules`."""
    return {module_path(m, root, packages) for m in reached_modules(entries, root, packages, built=built)}  # type: ignore[misc]
