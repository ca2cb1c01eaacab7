"""Digests of every corruption's output, for the instruction-set test (run as ``python -m tests.corruptions.isa_digest``).

Prints one JSON object:

- ``runtime``: which SIMD paths OpenCV, numpy and torch use in this process (the dispatch switches
  ``OPENCV_CPU_DISABLE``, ``NPY_DISABLE_CPU_FEATURES``, ``ATEN_CPU_CAPABILITY`` must show here);
- ``digests``: sha256 of the opencv backend's bytes per condition, camera and depth mode (every
  condition and severity of ``configs/tiny.yaml``, both cameras of the stereo test street, with
  depth and with the depth-free fallback, sensor noise on), each also replayed from its record's
  JSON (asserted equal in-process);
- ``kornia``: with ``--kornia``, the same for the torch backend on the CPU (reported, not required to match);
- ``canary``: digests of float maths known to depend on the instruction set (``cv2.exp``,
  ``cv2.GaussianBlur`` on floats, ``np.exp`` on float32, ``torch.exp``), which show that a switch
  took effect.
"""

from __future__ import annotations

import hashlib
import json
import sys

import cv2
import numpy as np


def _sha(array: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()[:20]


def runtime() -> dict[str, object]:
    import torch
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return {
        "opencv": cv2.getCPUFeaturesLine(),
        "numpy_dispatch": [f for f in __cpu_dispatch__ if __cpu_features__.get(f)],
        "torch": torch.backends.cpu.get_cpu_capability(),
    }


def digests(height: int, width: int, frames: int, with_kornia: bool) -> tuple[dict[str, str], dict[str, str]]:
    import corruptions
    from tests.corruptions.conftest import CONDITIONS, level
    from tests.corruptions.scene import stereo_street

    rig = stereo_street(frames, height, width)
    opencv, kornia = {}, {}
    for condition in CONDITIONS:
        name, severity, table = level(condition)
        records = corruptions.sample_rig(name, severity, table, seed=0, sequence="08", frames=list(range(frames)))
        for camera, (images, depth, k) in rig.items():
            for mode, d in (("depth", depth), ("fallback", None)):
                record = records[camera]
                out = corruptions.apply(images, record, depth=d, intrinsics=k)
                replay = corruptions.apply(images, corruptions.record_from_json(json.loads(json.dumps(record.to_json()))),
                                           depth=d, intrinsics=k)
                assert np.array_equal(out, replay), (condition, camera, mode)
                key = f"{condition}/{camera}/{mode}"
                opencv[key] = _sha(out)
                if with_kornia:
                    kornia[key] = _sha(corruptions.apply(images, record, depth=d, intrinsics=k, backend="kornia", device="cpu"))
    return opencv, kornia


def canary() -> dict[str, str]:
    import torch

    rng = np.random.Generator(np.random.PCG64(0))
    x = rng.random((512, 1024), dtype=np.float32) * -8.0
    return {
        "cv2.exp": _sha(cv2.exp(x)),
        "cv2.GaussianBlur": _sha(cv2.GaussianBlur(x, (13, 13), 1.9)),
        "np.exp": _sha(np.exp(x)),
        "torch.exp": _sha(torch.exp(torch.from_numpy(x)).numpy()),
    }


def main() -> None:
    import torch

    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    args = [a for a in sys.argv[1:] if a != "--kornia"]
    height, width, frames = (int(v) for v in args[:3]) if len(args) >= 3 else (185, 610, 2)
    opencv, kornia = digests(height, width, frames, "--kornia" in sys.argv)
    print(json.dumps({"runtime": runtime(), "digests": opencv, "kornia": kornia, "canary": canary()}))


if __name__ == "__main__":
    main()
