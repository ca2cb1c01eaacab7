"""The opencv backend gives the same bytes whatever SIMD paths OpenCV, numpy and torch take.

Each run is a fresh interpreter (the dispatch switches are read at import) that corrupts two
185 x 610 frames of both cameras of the stereo test street with every condition and severity of
``configs/tiny.yaml``, with depth and with the depth-free fallback, sensor noise on, and replays
each record from its JSON (``tests/corruptions/isa_digest.py``). The switches are those of an
older CPU: ``OPENCV_CPU_DISABLE`` (no AVX, AVX2, FMA3), ``NPY_DISABLE_CPU_FEATURES`` (every
dispatched target the installed numpy found, ``X86_V3`` on an AVX2 machine with numpy 2.4) and
``ATEN_CPU_CAPABILITY=default``. The code before this test (``cv2.exp``, float ``GaussianBlur``,
``cv2.addWeighted``) changed 12 of these 44 outputs under the OpenCV switch alone.
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
OPENCV_OFF = "AVX2,FMA3,AVX,SSE4_2,SSE4_1,POPCNT,SSSE3"


def numpy_targets() -> str:
    """The numpy dispatch targets this machine uses (what ``np.show_runtime()`` lists as found)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return ",".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f))


SWITCHES = {
    "opencv": {"OPENCV_CPU_DISABLE": OPENCV_OFF},
    "numpy": {"NPY_DISABLE_CPU_FEATURES": numpy_targets()},
    "torch": {"ATEN_CPU_CAPABILITY": "default"},
}
SWITCHES["all"] = {k: v for env in list(SWITCHES.values()) for k, v in env.items()}


def opencv_uses(features_line: str, feature: str) -> bool:
    """Whether ``cv2.getCPUFeaturesLine()`` lists ``feature`` as in use (``*AVX2``, not ``*AVX2?``)."""
    return feature in {token.lstrip("*") for token in features_line.split() if not token.endswith("?")}


@functools.lru_cache(maxsize=None)
def run(name: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in SWITCHES["all"]}
    env.update(SWITCHES.get(name, {}))
    out = subprocess.run([sys.executable, "-m", "tests.corruptions.isa_digest"], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@pytest.mark.parametrize("name", list(SWITCHES))
def test_every_corruption_gives_the_same_bytes_under_the_dispatch_switches(name) -> None:
    base, switched = run("none"), run(name)
    if name in ("opencv", "all"):
        assert not opencv_uses(switched["runtime"]["opencv"], "AVX2") and not opencv_uses(switched["runtime"]["opencv"], "AVX")
    if name in ("numpy", "all"):
        assert switched["runtime"]["numpy_dispatch"] == []
    if name in ("torch", "all"):
        assert switched["runtime"]["torch"] == "DEFAULT"
    assert len(base["digests"]) == 44  # 11 conditions x 2 cameras x (depth, fallback)
    differ = sorted(k for k, v in base["digests"].items() if switched["digests"][k] != v)
    assert not differ, f"{name}: {len(differ)} outputs changed: {differ[:6]}"


def test_the_switches_change_instruction_set_dependent_maths() -> None:
    """The canaries show the switches took effect: float GaussianBlur (OpenCV) and float32 exp (numpy) change."""
    base = run("none")["canary"]
    if opencv_uses(run("none")["runtime"]["opencv"], "AVX2"):
        assert run("opencv")["canary"]["cv2.GaussianBlur"] != base["cv2.GaussianBlur"]
    if SWITCHES["numpy"]["NPY_DISABLE_CPU_FEATURES"]:
        assert run("numpy")["canary"]["np.exp"] != base["np.exp"]
