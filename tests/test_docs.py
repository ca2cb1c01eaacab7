"""What the documentation shows of the library works: every ``python`` code block in ``docs/`` and the
README runs, and every library name in backticks (``reliocc.metrics.OccupancyMetrics``) imports.

The python blocks of one document are one program: they run in order in one process, each seeing
what the blocks before it defined (as a reader follows them). A block fenced ```` ```py ```` is an
excerpt of another project's code (a patch to MonoScene's writer, say): it is not run, and it must
not use this library (what the library offers is shown in runnable blocks)."""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
EXCERPT = re.compile(r"^```py\n(.*?)^```", re.S | re.M)
NAME = re.compile(r"`((?:reliocc|corruptions)(?:\.[A-Za-z_][A-Za-z0-9_]*)+)(?:\([^`]*\))?`")


def blocks() -> list[tuple[str, list[str]]]:
    """(document, its python blocks in order) for every document that has any."""
    found = []
    for doc in DOCS:
        code = [match.group(1) for match in FENCE.finditer(doc.read_text())]
        if code:
            found.append((str(doc.relative_to(ROOT)), code))
    return found


RUNNER = """
import sys, traceback
blocks = {blocks!r}
namespace = {{"__name__": "__main__"}}
for i, code in enumerate(blocks, start=1):
    try:
        exec(compile(code, f"{where} block {{i}}", "exec"), namespace)
    except Exception:
        traceback.print_exc()
        sys.exit(f"{where}: block {{i}} fails")
"""


def _params_paths() -> set[str]:
    """Every key path of params.yaml (``corruptions.fog.strong.beta_per_m``): such spans name settings, not code."""
    paths: set[str] = set()

    def walk(node, prefix: str) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                path = f"{prefix}.{key}" if prefix else str(key)
                paths.add(path)
                walk(value, path)

    walk(yaml.safe_load((ROOT / "params.yaml").read_text()), "")
    return paths


def names() -> list[tuple[str, str]]:
    settings = _params_paths()
    found = {}
    for doc in DOCS:
        for match in NAME.finditer(doc.read_text()):
            if match.group(1) not in settings:
                found.setdefault(match.group(1), str(doc.relative_to(ROOT)))
    return sorted(found.items())


def test_the_docs_show_code_and_names_at_all() -> None:
    assert len(blocks()) >= 2 and len(names()) >= 20


@pytest.mark.parametrize("where, code", blocks(), ids=[b[0] for b in blocks()])
def test_code_blocks_run(where: str, code: list[str], tmp_path: Path) -> None:
    program = RUNNER.format(blocks=code, where=where)
    done = subprocess.run([sys.executable, "-c", program], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{where} fails:\n{done.stderr[-3000:]}"


def test_excerpts_of_other_code_do_not_call_the_library() -> None:
    for doc in DOCS:
        for match in EXCERPT.finditer(doc.read_text()):
            assert not re.search(r"\b(import|from)\s+(reliocc|corruptions)\b|\breliocc\.", match.group(1)), doc


@pytest.mark.parametrize("name, where", names(), ids=[n[0] for n in names()])
def test_named_object_imports(name: str, where: str) -> None:
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attribute in parts[cut:]:
            assert hasattr(obj, attribute), f"{where}: `{name}`: {'.'.join(parts[:cut])} has no {attribute!r}"
            obj = getattr(obj, attribute)
        return
    pytest.fail(f"{where}: `{name}` names no importable module")
