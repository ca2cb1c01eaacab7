"""The package stands alone: it imports neither reliocc nor pipeline, and numpy users never load torch."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "corruptions"


def test_no_import_of_reliocc_or_pipeline() -> None:
    for path in PACKAGE.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in ("reliocc", "pipeline"), f"{path.name} imports {name}"


def test_numpy_path_does_not_import_torch() -> None:
    code = (
        "import sys, numpy as np, corruptions as c;"
        "t = c.FogSeverity(beta_per_m=0.01, airlight=(0.8, 0.8), fallback_camera_height_m=1.65, fallback_max_distance_m=80.0);"
        "c.corrupt(np.zeros((1, 8, 8, 3), np.uint8), 'fog', 'weak', t, seed=0, sequence='s');"
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=PACKAGE.parent, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_names_alone_load_no_corruption_code() -> None:
    """``import corruptions`` and the names grammar load neither numpy, OpenCV nor any corruption module."""
    code = (
        "import sys, corruptions as c;"
        "assert c.parse_condition('snow-strong') == ('snow', 'strong') and c.condition_name('fog', 'weak') == 'fog-weak';"
        "assert c.names()[:4] == ('frame_drop', 'sunlight', 'fog', 'rain');"
        "print(sorted(m for m in sys.modules if m.startswith('corruptions') or m in ('numpy', 'cv2', 'torch')))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=PACKAGE.parent, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['corruptions', 'corruptions.errors', 'corruptions.naming']"


def imported_modules(path: Path) -> set[str]:
    """Every module an ``import`` statement of the file names (those inside functions too)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
    return found


def test_torch_helpers_import_no_corruption_and_no_module_imports_by_name() -> None:
    """No import cycle hides behind ``importlib``: each corruption's torch code is in its own module, the
    shared torch helpers import no corruption, and only the lazy ``__init__`` and the registry (whose targets
    are spelled out in ``registry.MODULES``, so the project's import graph sees them) use importlib."""
    from corruptions.naming import CORRUPTIONS

    corruption_modules = {f"corruptions.{name}" for name in (*CORRUPTIONS, "clean", "registry", "api", "rig")}
    assert not imported_modules(PACKAGE / "torch_ops.py") & corruption_modules
    for path in PACKAGE.glob("*.py"):
        if path.name not in ("__init__.py", "registry.py"):
            assert "importlib" not in {m.split(".")[0] for m in imported_modules(path)}, path.name
    for name in CORRUPTIONS:  # every corruption is its own module with both backends
        assert (PACKAGE / f"{name}.py").is_file()
        assert "torch" not in {m.split(".")[0] for m in _top_level_imports(PACKAGE / f"{name}.py")}, name


def _top_level_imports(path: Path) -> set[str]:
    """Modules imported at module level (not inside a function or an ``if TYPE_CHECKING`` block)."""
    found = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
    return found


def test_the_registry_loads_each_module_when_asked_and_checks_it(monkeypatch) -> None:
    import importlib

    import pytest

    import corruptions
    from corruptions import registry, snow

    assert registry.names() == corruptions.names() == tuple(registry.MODULES)[1:]
    assert all(registry.get(n) is importlib.import_module(registry.MODULES[n]).SPEC for n in registry.MODULES)
    assert corruptions.SnowSeverity is snow.SnowSeverity  # found by name, no export written for it
    registry._load.cache_clear()
    monkeypatch.setitem(registry.MODULES, "snow", "corruptions.fog")  # a module whose SPEC is another's
    with pytest.raises(TypeError, match="named 'snow'"):
        registry.get("snow")
    registry._load.cache_clear()


def test_one_corruption_loads_no_other_corruptions_code() -> None:
    code = ("import sys, corruptions; corruptions.get('fog'); "
            "print(sorted(m for m in sys.modules if m in ('corruptions.rain', 'corruptions.snow', 'corruptions.sunlight', "
            "'corruptions.frame_drop', 'corruptions.fog')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "['corruptions.fog']"
