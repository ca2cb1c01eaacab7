"""Reading a KITTI odometry / SemanticKITTI sequence and writing SSC predictions, with numpy and OpenCV only.

Written for this example from the published format descriptions (KITTI odometry devkit, SemanticKITTI's
SSC task); it shares no code with the benchmark it is evaluated by.

    SEQ/calib.txt          "P0: 12 numbers" ... "P3:", "Tr:" (3x4, velodyne -> camera 0)
    SEQ/poses.txt          one 3x4 camera-0 pose per frame (in frame 0's camera-0 frame), row-major
    SEQ/image_2/FFFFFF.png left colour camera, SEQ/image_3/FFFFFF.png right colour camera
    PRED/sequences/SS/predictions/FFFFFF.label      uint16 little-endian raw ids, flat C order (x, y, z)
    PRED/sequences/SS/predictions/FFFFFF.conf.npz   confidence, p_empty: (X, Y, Z) float16
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import cv2
import numpy as np


class InputError(Exception):
    """A file of the input tree is missing or malformed (the message names it)."""


def read_calibration(path: Path) -> dict[str, np.ndarray]:
    """``P2``, ``P3`` (3, 4) and ``Tr`` (4, 4) of a ``calib.txt``."""
    if not path.is_file():
        raise InputError(f"{path}: calibration file not found")
    matrices: dict[str, np.ndarray] = {}
    for line in path.read_text().splitlines():
        key, _, values = line.partition(":")
        if values.strip():
            try:
                matrices[key.strip()] = np.array([float(v) for v in values.split()], dtype=np.float64)
            except ValueError:
                raise InputError(f"{path}: {key.strip()} holds a value that is not a number") from None
    out = {}
    for key in ("P2", "P3", "Tr"):
        if key not in matrices or matrices[key].size != 12:
            raise InputError(f"{path}: expected a line '{key}: <12 numbers>'")
        out[key] = matrices[key].reshape(3, 4)
    tr = np.eye(4)
    tr[:3] = out["Tr"]
    out["Tr"] = tr
    return out


def read_poses(path: Path) -> np.ndarray:
    """(N, 4, 4) camera-0 poses of ``poses.txt``."""
    if not path.is_file():
        raise InputError(f"{path}: poses file not found (needed to fuse previous frames; use --history 0 without it)")
    rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    if not rows or any(len(r) != 12 for r in rows):
        raise InputError(f"{path}: expected 12 numbers per line (a 3x4 pose)")
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3] = np.asarray(rows, dtype=np.float64).reshape(-1, 3, 4)
    return poses


def frame_numbers(folder: Path) -> list[int]:
    """Sorted frame numbers of the ``FFFFFF.png`` files of an image folder."""
    if not folder.is_dir():
        raise InputError(f"{folder}: image folder not found")
    return sorted(int(name[:6]) for name in os.listdir(folder)
                  if len(name) == 10 and name.endswith(".png") and name[:6].isdigit())


def read_rgb(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a PNG."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise InputError(f"{path}: not a readable image")
    return image[:, :, ::-1].copy()


def _replace(path: Path, write) -> None:
    """Write through a temporary file in the same folder, then rename (no half-written file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")  # created with the process's umask
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_prediction(folder: Path, frame: int, raw_ids: np.ndarray, confidence: np.ndarray, p_empty: np.ndarray) -> None:
    """``FFFFFF.label`` (uint16 raw ids) and ``FFFFFF.conf.npz`` (float16) of one frame, each atomically."""
    name = f"{frame:06d}"
    _replace(folder / f"{name}.label", lambda tmp: raw_ids.astype("<u2").tofile(tmp))

    arrays = {"confidence": confidence.astype(np.float16), "p_empty": p_empty.astype(np.float16)}
    _replace(folder / f"{name}.conf.npz", lambda tmp: write_npz(tmp, arrays))


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """A compressed ``.npz`` (what ``np.load`` reads) whose bytes depend only on the arrays: unlike
    ``np.savez_compressed``, every member carries the same fixed timestamp."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for key, array in arrays.items():
            member = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            member.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(member, "w") as handle:
                np.lib.format.write_array(handle, np.ascontiguousarray(array), allow_pickle=False)
