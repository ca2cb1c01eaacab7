"""Byte equality across processes: a fresh interpreter (other hash salt, other thread count) writes the same bytes."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

from tests.corruptions.conftest import CONDITIONS, corrupt

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = """
import hashlib, sys, cv2
from tests.corruptions.conftest import CONDITIONS, corrupt
from tests.corruptions.scene import street_sequence
cv2.setNumThreads(int(sys.argv[1]))
frames, depth, k = street_sequence(4, 48, 160)
for condition in CONDITIONS:
    out, record = corrupt(condition, frames, frame_indices=[10, 11, 12, 13], depth=depth, intrinsics=k)
    print(condition, hashlib.sha256(out.tobytes()).hexdigest())
"""


def start(threads: int, salt: int) -> subprocess.Popen:
    env = {**os.environ, "PYTHONHASHSEED": str(salt)}
    return subprocess.Popen([sys.executable, "-c", SCRIPT, str(threads)], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_two_processes_same_bytes() -> None:
    from tests.corruptions.scene import street_sequence

    children = [start(1, 1), start(2, 99)]  # run while this process computes its own
    frames, depth, k = street_sequence(4, 48, 160)
    local = "".join(
        f"{c} {hashlib.sha256(corrupt(c, frames, frame_indices=[10, 11, 12, 13], depth=depth, intrinsics=k)[0].tobytes()).hexdigest()}\n"
        for c in CONDITIONS
    )
    for child in children:
        out, err = child.communicate(timeout=120)
        assert child.returncode == 0, err
        assert out == local
