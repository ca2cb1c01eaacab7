"""The same world on every machine: the generator's bytes do not depend on the CPU's instruction set.

numpy's transcendental ufuncs and BLAS pick CPU-specific code paths at run time (AVX-512 SVML, the
OpenBLAS kernel of the CPU), whose last bits differ; the generator uses ``exactmath`` and
``transforms`` instead, IEEE basic operations only. Checked three ways: (1) the generator's source
calls none of the CPU-dependent functions; (2) a world generated under the CPU-dispatch switches of
OpenCV, numpy, torch and OpenBLAS has the bytes of one generated without them; (3) a small world and
the exact functions have the committed hashes, so a machine that computes other bits fails here.
"""

from __future__ import annotations

import ast
import hashlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from reliocc.data.synthetic import exactmath as em
from reliocc.data.synthetic import transforms as tf

PACKAGE = Path(__file__).resolve().parents[2] / "reliocc" / "data" / "synthetic"
SWITCHES = {
    "OPENCV_CPU_DISABLE": "AVX2,FMA3,AVX,SSE4_2,SSE4_1,POPCNT,SSSE3",
    # numpy >= 2.4 names its dispatch targets X86_V2 (baseline) / X86_V3 (AVX2, FMA3) / X86_V4 (AVX-512);
    # older numpy takes the feature names (AVX512F AVX2 FMA3) and ignores unknown ones
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
    "ATEN_CPU_CAPABILITY": "default",
    "OPENBLAS_CORETYPE": "Prescott",
}
TINY = dict(seed=11, sequences={"train": 1, "calib": 0, "val": 1}, frames_per_sequence={"train": 6, "calib": 6, "val": 6},
            first_label={"train": 0, "calib": 0, "val": 5}, label_every=5, image_width=96, image_height=32,
            grid=(64, 64, 8), sweep_step_m=8.0)
TINY_HASH = "sha256:ec709ba82fa8594644c491816f0b7fe37f201146535d577d80e3235324e67f0d"
"""Content hash of the TINY world (generator version synthetic-street-3); update it with the version."""

_FORBIDDEN_NP = {"exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "sin", "cos", "tan", "arcsin", "arccos",
                 "arctan", "arctan2", "sinh", "cosh", "tanh", "power", "float_power", "hypot", "cbrt", "dot", "matmul",
                 "einsum", "inner", "vdot", "tensordot", "linalg", "degrees", "radians", "deg2rad", "rad2deg"}
_FORBIDDEN_MATH = {"exp", "expm1", "log", "log2", "log10", "log1p", "sin", "cos", "tan", "asin", "acos", "atan",
                   "atan2", "sinh", "cosh", "tanh", "pow", "hypot", "cbrt", "exp2", "dist"}
_FORBIDDEN_RNG = {"normal", "poisson", "exponential", "gamma", "beta", "lognormal", "standard_exponential",
                  "standard_gamma", "binomial", "weibull", "vonmises"}


def _violations(path: Path) -> list[str]:
    """CPU-dependent calls in one source file: numpy / math transcendentals, BLAS, ``@``, ``**`` other than 2."""
    tree = ast.parse(path.read_text())
    lines = path.read_text().splitlines()
    out = []
    for node in ast.walk(tree):
        line = lines[node.lineno - 1] if hasattr(node, "lineno") else ""
        if "exact-ok" in line:
            continue
        where = f"{path.name}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            if node.value.id == "np" and node.attr in _FORBIDDEN_NP:
                out.append(f"{where} np.{node.attr}")
            if node.value.id == "math" and node.attr in _FORBIDDEN_MATH and path.name != "exactmath.py":
                out.append(f"{where} math.{node.attr}")
            if node.value.id in ("rng", "sub") and node.attr in _FORBIDDEN_RNG:
                out.append(f"{where} {node.value.id}.{node.attr}")
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.MatMult):
            out.append(f"{where} @")
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            exponent = node.right
            if not (isinstance(exponent, ast.Constant) and exponent.value == 2) and not (
                    isinstance(exponent, ast.Constant) and isinstance(node.left, ast.Constant)):
                out.append(f"{where} ** {ast.unparse(exponent)}")
    return sorted(out, key=lambda v: int(v.split(" ", 1)[0].rsplit(":", 1)[1]))


def test_the_generator_calls_no_cpu_dependent_function() -> None:
    found = [v for path in sorted(PACKAGE.glob("*.py")) for v in _violations(path)]
    assert not found, "CPU-dependent math in the generator (use exactmath / transforms): " + ", ".join(found)


def test_the_audit_catches_what_it_should(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("import math\nimport numpy as np\n"
                   "a = np.exp(1.0)\nb = x @ y\nc = x ** 2.2\nd = math.sin(1.0)\ne = rng.poisson(3)\nf = x ** 2\n"
                   "g = np.sqrt(2.0)\nh = np.exp(2.0)  # exact-ok: a constant\n")
    assert [v.split(" ", 1)[1] for v in _violations(bad)] == ["np.exp", "@", "** 2.2", "math.sin", "rng.poisson"]


def test_exact_functions_agree_with_the_c_library() -> None:
    rng = np.random.default_rng(0)

    def ulps(a, b):
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        return float((np.abs(a - b) / np.spacing(np.maximum(np.abs(b), 1e-300))).max())

    x = rng.uniform(-700, 700, 20000)
    assert ulps(em.exp(x), [math.exp(v) for v in x]) <= 2
    x = np.exp(rng.uniform(-700, 700, 20000))
    assert ulps(em.log(x), [math.log(v) for v in x]) <= 2
    x = rng.uniform(0, 1, 20000)
    assert ulps(em.power(x, 1 / 2.2), x ** (1 / 2.2)) <= 4  # exact-ok: the reference
    x = rng.uniform(-1e4, 1e4, 20000)
    s, c = em.sincos(x)
    assert np.abs(s - np.sin(x)).max() < 4e-16 * 10 and np.abs(c - np.cos(x)).max() < 4e-15  # exact-ok: the reference
    y, x = rng.uniform(-5, 5, 20000), rng.uniform(-5, 5, 20000)
    assert np.abs(em.atan2(y, x) - np.arctan2(y, x)).max() < 1e-15  # exact-ok: the reference
    assert float(em.exp(-1000.0)) == 0.0 and float(em.exp(1000.0)) == math.inf and float(em.log(0.0)) == -math.inf
    assert float(em.power(0.0, 2.2)) == 0.0 and np.isnan(em.log(-1.0))


def test_exact_functions_give_the_same_bits_for_scalars_and_arrays() -> None:
    rng = np.random.default_rng(1)
    for fn, x in ((em.exp, rng.uniform(-740, 709, 300)), (em.log, np.exp(rng.uniform(-700, 700, 300))),
                  (em.sin, rng.uniform(-1e4, 1e4, 300)), (em.cos, rng.uniform(-1e4, 1e4, 300)),
                  (em.atan, rng.uniform(-50, 50, 300))):
        array = fn(x)
        scalars = np.array([float(fn(v)) for v in x])
        assert np.array_equal(array.view(np.int64), scalars.view(np.int64)), fn.__name__


def test_exact_functions_have_the_committed_bits() -> None:
    """A fixed grid of inputs through every exact function: the hash is the same on every CPU."""
    x = np.linspace(-30.0, 30.0, 4001)
    parts = [em.exp(x), em.log(np.abs(x) + 1e-3), em.power(np.abs(x), 1 / 2.2), em.sin(x * 37.0), em.cos(x * 37.0),
             em.atan2(x, x[::-1] + 0.5), tf.rotation_zyx(x[:50], x[50:100] / 40, x[100:150] / 40),
             tf.inverse(np.array([[2.0, 1, 0, 3], [0, 1, 4, 1], [1, 0, 1, 0], [0, 2, 1, 1]]))]
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(p, dtype=np.float64).tobytes() for p in parts)).hexdigest()
    assert digest == EXACT_HASH, digest


EXACT_HASH = "c3e0590ecb575e0534288e600e074473e43b2fa20bb59d01f5220200c178abe9"
"""sha256 of the exact functions on the fixed grid above (the same on every CPU; computed on AMD EPYC AVX2)."""


def _generate(out: Path, env: dict[str, str]) -> dict:
    code = ("import sys; from reliocc.data.synthetic.config import SyntheticConfig; "
            "from reliocc.data.synthetic.writer import generate_dataset; "
            f"generate_dataset(sys.argv[1], SyntheticConfig(**{TINY!r}), workers=1)")
    subprocess.run([sys.executable, "-c", code, str(out)], check=True, env={**os.environ, **env})
    return json.loads((out / "manifest.json").read_text())


@pytest.mark.slow
def test_the_world_has_the_same_bytes_under_the_cpu_dispatch_switches(tmp_path: Path) -> None:
    plain = _generate(tmp_path / "plain", {})
    switched = _generate(tmp_path / "switched", SWITCHES)
    assert plain["content_hash"] == switched["content_hash"]
    assert plain["content_hash"] == TINY_HASH, plain["content_hash"]


def test_numpy_takes_the_dispatch_switch() -> None:
    """The switch names are the installed numpy's: under them numpy dispatches to no AVX2 / AVX-512 target."""
    probe = ("import json\n"
             "from numpy._core._multiarray_umath import __cpu_features__ as f\n"
             "print(json.dumps({k: bool(v) for k, v in f.items()}))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         env={**os.environ, "NPY_DISABLE_CPU_FEATURES": SWITCHES["NPY_DISABLE_CPU_FEATURES"]})
    assert out.returncode == 0, out.stderr
    features = json.loads(out.stdout)
    assert "X86_V3" in features and not features["X86_V3"] and not features.get("X86_V4", False)
