"""The package stands alone: it imports neither reliocc nor pipeline, and numpy users never load torch."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "corruptions"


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


def test_package_docstring_example_runs() -> None:
    import doctest

    import corruptions

    assert doctest.testmod(corruptions).failed == 0
