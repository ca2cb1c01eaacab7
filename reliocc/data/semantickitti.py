"""Read and write the SemanticKITTI semantic scene completion format, byte-compatible.

Layout of one sequence (``root/sequences/SS/``)::

    calib.txt               P0..P3 (3x4 projections), Tr (3x4 velodyne -> camera 0)
    poses.txt               one 3x4 row-major camera-0 pose per frame, in frame 0's camera-0 frame
    image_2/FFFFFF.png      left colour camera (KITTI camera 2, projection P2), 8-bit RGB
    image_3/FFFFFF.png      right colour camera (camera 3, P3), same size; optional (stereo stages need it)
    depth_2/FFFFFF.png      (this project) 16-bit millimetres along camera 2's rays, 0 = no hit (sky)
    depth_3/FFFFFF.png      (this project) the same along camera 3's rays
    voxels/FFFFFF.bin       scan occupancy, 1 bit per voxel, packed MSB first
    voxels/FFFFFF.label     raw label ids, uint16 little-endian per voxel
    voxels/FFFFFF.invalid   never-observed voxels, 1 bit per voxel, packed MSB first

Voxel files are flat C order over (x, y, z), z fastest. Every reader checks the size against the
grid it is told to expect and names the file and the expected size when they differ.

Cameras are named by their image folder (``CAMERAS``: ``image_2``, ``image_3``). P2 and P3 of a
rectified KITTI calibration share the intrinsics K, ``P3 = K [I | t3]``, and differ by a horizontal
offset: the stereo baseline is ``B = (P2[0, 3] - P3[0, 3]) / fx`` (``Calib.stereo_baseline_m``).
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from reliocc.atomic import atomic_file
from reliocc.classes import IGNORE, known_raw_ids, remap_lut
from reliocc.data.grid import VoxelGrid
from reliocc.errors import ConfigError, DataFormatError, GridMismatchError

__all__ = [
    "Calib", "read_calib", "write_calib", "read_poses", "write_poses", "read_image", "write_image",
    "read_depth", "write_depth", "read_bits", "write_bits", "read_raw_labels", "write_raw_labels",
    "read_voxels", "write_voxels", "remap_labels", "list_labelled_frames", "list_frames",
    "sequence_dir", "frame_name", "DEPTH_MAX_M", "CAMERAS", "image_path", "depth_path", "read_image_size",
    "sequence_cameras", "check_stereo_sequence", "stereo_path", "STEREO_FOLDER",
]

STEREO_FOLDER = "stereo_2"
"""Folder of a sequence holding camera 2's stereo depth (beside ``image_2/`` and ``depth_2/``)."""
DEPTH_MAX_M = 65.535
"""Largest depth a uint16 millimetre PNG can hold; farther hits are saturated to it."""

CAMERAS = ("image_2", "image_3")
"""Image folders of the colour cameras: left (KITTI camera 2, ``P2``) and right (camera 3, ``P3``)."""
_DEPTH_FOLDER = {"image_2": "depth_2", "image_3": "depth_3"}
_STEREO_OFFSET_TOLERANCE = 0.02
"""Largest |dy|, |dz| of camera 3's offset from camera 2, as a fraction of the baseline (KITTI: 0.6 %)."""
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_CALIB_KEYS = ("P0", "P1", "P2", "P3", "Tr")
_FRAME_RE = re.compile(r"^(\d{6})$")
_LABEL_LUT = remap_lut()
_KNOWN_RAW = np.zeros(1 << 16, dtype=bool)
_KNOWN_RAW[known_raw_ids()] = True


@dataclass(frozen=True, slots=True, kw_only=True)
class Calib:
    """Calibration of one sequence: projections ``P0..P3`` (3, 4) and ``Tr`` (4, 4) velodyne -> camera 0.

    ``source`` names where it came from (the ``calib.txt`` path) in error messages.
    """

    P0: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    P3: np.ndarray
    Tr: np.ndarray
    source: str = field(default="calib", compare=False)

    @property
    def K2(self) -> np.ndarray:
        """Intrinsics of camera 2, (3, 3) pixels."""
        return self.P2[:, :3].copy()

    @property
    def cam0_to_cam2(self) -> np.ndarray:
        """(4, 4) translation from camera 0 to camera 2 coordinates implied by ``P2 = K2 [I | t]``."""
        out = np.eye(4)
        out[:3, 3] = np.linalg.solve(self.P2[:, :3], self.P2[:, 3])
        return out

    @property
    def velo_to_cam2(self) -> np.ndarray:
        """(4, 4) velodyne -> camera 2 coordinates, so that ``K2 @ velo_to_cam2[:3] == P2 @ Tr``."""
        return self.cam0_to_cam2 @ self.Tr

    @property
    def K3(self) -> np.ndarray:
        """Intrinsics of camera 3, (3, 3) pixels (equal to ``K2`` for a rectified pair)."""
        return self.P3[:, :3].copy()

    @property
    def cam0_to_cam3(self) -> np.ndarray:
        """(4, 4) translation from camera 0 to camera 3 coordinates implied by ``P3 = K3 [I | t3]``."""
        if abs(np.linalg.det(self.P3[:, :3])) < 1e-12:
            raise DataFormatError(f"{self.source}: P3's left 3x3 block is singular, expected camera intrinsics")
        out = np.eye(4)
        out[:3, 3] = np.linalg.solve(self.P3[:, :3], self.P3[:, 3])
        return out

    @property
    def velo_to_cam3(self) -> np.ndarray:
        """(4, 4) velodyne -> camera 3 coordinates, so that ``K3 @ velo_to_cam3[:3] == P3 @ Tr``."""
        return self.cam0_to_cam3 @ self.Tr

    @property
    def stereo_baseline_m(self) -> float:
        """Metres from camera 2 to camera 3 along x, ``(P2[0, 3] - P3[0, 3]) / fx`` (KITTI 04-10: 0.5379 m).

        Raises:
            DataFormatError: P2 and P3 are not a rectified pair (naming ``source``): different K,
                an offset that is not horizontal (|dy| or |dz| over 2 % of the baseline), or B <= 0.
        """
        K2, K3 = self.P2[:, :3], self.P3[:, :3]
        fx = float(K2[0, 0])
        where = f"{self.source}: P2 and P3 are not a rectified stereo pair"
        if not np.all(np.isfinite(self.P3)) or np.abs(K3 - K2).max() > 1e-6 * max(abs(fx), 1.0):
            raise DataFormatError(f"{where}: their left 3x3 blocks differ, expected the same intrinsics K")
        baseline = float((self.P2[0, 3] - self.P3[0, 3]) / fx)
        if not baseline > 0:
            raise DataFormatError(f"{where}: baseline (P2[0,3] - P3[0,3]) / fx = {baseline:.4g} m, expected > 0 "
                                  "(camera 3 right of camera 2)")
        offset = np.linalg.solve(K2, self.P2[:, 3]) - np.linalg.solve(K2, self.P3[:, 3])  # camera 3's centre - camera 2's
        if max(abs(offset[1]), abs(offset[2])) > _STEREO_OFFSET_TOLERANCE * baseline:
            raise DataFormatError(
                f"{where}: camera 3 is offset by ({offset[0]:.4f}, {offset[1]:.4f}, {offset[2]:.4f}) m from camera 2, "
                f"expected a horizontal offset (|dy|, |dz| <= {_STEREO_OFFSET_TOLERANCE:.0%} of the baseline)")
        return baseline


def sequence_dir(root: str | os.PathLike[str], sequence: str) -> Path:
    """``root/sequences/SS``."""
    return Path(root) / "sequences" / sequence


def frame_name(frame: int) -> str:
    """Six-digit frame name, ``12 -> '000012'``."""
    return f"{frame:06d}"


# ----------------------------------------------------------------------------- calibration, poses


def read_calib(path: str | os.PathLike[str]) -> Calib:
    """Read ``calib.txt``: lines ``KEY: v1 .. v12``; ``P0..P3`` and ``Tr`` are required."""
    path = Path(path)
    text = _read_text(path, "calibration file")
    values: dict[str, np.ndarray] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        key, sep, rest = line.partition(":")
        if not sep:
            raise DataFormatError(f"{path}:{number}: expected 'KEY: 12 numbers', got {line[:40]!r}")
        try:
            row = np.array([float(v) for v in rest.split()], dtype=np.float64)
        except ValueError:
            raise DataFormatError(f"{path}:{number}: {key.strip()} holds a value that is not a number") from None
        values[key.strip()] = row
    for key in _CALIB_KEYS:
        if key not in values:
            raise DataFormatError(f"{path}: missing calibration key {key!r} (expected {', '.join(_CALIB_KEYS)})")
        if values[key].size != 12:
            raise DataFormatError(f"{path}: {key} has {values[key].size} values, expected 12 (a 3x4 matrix)")
    tr = np.eye(4)
    tr[:3] = values["Tr"].reshape(3, 4)
    p2 = values["P2"].reshape(3, 4)
    if abs(np.linalg.det(p2[:, :3])) < 1e-12:
        raise DataFormatError(f"{path}: P2's left 3x3 block is singular, expected camera intrinsics")
    return Calib(P0=values["P0"].reshape(3, 4), P1=values["P1"].reshape(3, 4), P2=p2,
                 P3=values["P3"].reshape(3, 4), Tr=tr, source=str(path))


def write_calib(path: str | os.PathLike[str], calib: Calib) -> None:
    """Write ``calib.txt`` in KITTI's layout (``%.12e``, one matrix per line)."""
    lines = []
    for key in _CALIB_KEYS:
        matrix = getattr(calib, key)[:3].reshape(-1)
        lines.append(f"{key}: " + " ".join(f"{v:.12e}" for v in matrix))
    _write_text(path, "\n".join(lines) + "\n")


def read_poses(path: str | os.PathLike[str]) -> np.ndarray:
    """Read ``poses.txt``: (N, 4, 4) float64 camera-0 poses in frame 0's camera-0 frame."""
    path = Path(path)
    text = _read_text(path, "poses file")
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = [float(v) for v in line.split()]
        except ValueError:
            raise DataFormatError(f"{path}:{number}: a value is not a number") from None
        if len(row) != 12:
            raise DataFormatError(f"{path}:{number}: {len(row)} values, expected 12 (a 3x4 pose)")
        rows.append(row)
    if not rows:
        raise DataFormatError(f"{path}: no poses, expected one 3x4 pose per line")
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :] = np.asarray(rows, dtype=np.float64).reshape(-1, 3, 4)
    return poses


def write_poses(path: str | os.PathLike[str], poses: np.ndarray) -> None:
    """Write (N, 4, 4) or (N, 3, 4) poses as KITTI's ``poses.txt`` (``%.9e``, 12 values a line)."""
    poses = np.asarray(poses, dtype=np.float64)
    lines = [" ".join(f"{v:.9e}" for v in pose[:3].reshape(-1)) for pose in poses]
    _write_text(path, "\n".join(lines) + "\n")


# ----------------------------------------------------------------------------- images and depth


def read_image(path: str | os.PathLike[str]) -> np.ndarray:
    """Read an 8-bit colour PNG as (H, W, 3) uint8 RGB."""
    path = Path(path)
    image = _imread(path, cv2.IMREAD_UNCHANGED)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] not in (3, 4):
        raise DataFormatError(f"{path}: expected an 8-bit RGB image, got dtype {image.dtype} shape {image.shape}")
    return np.ascontiguousarray(image[:, :, 2::-1])


def write_image(path: str | os.PathLike[str], rgb: np.ndarray) -> None:
    """Write (H, W, 3) uint8 RGB as a PNG (atomically)."""
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise DataFormatError(f"{path}: image must be (H, W, 3) uint8, got {rgb.dtype} {rgb.shape}")
    _imwrite(path, np.ascontiguousarray(rgb[:, :, ::-1]), compression=1)  # camera noise: higher levels gain ~2 %


def read_image_size(path: str | os.PathLike[str]) -> tuple[int, int]:
    """(W, H) pixels of a PNG from its header alone (no decoding)."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            head = f.read(24)
    except FileNotFoundError:
        raise DataFormatError(f"{path}: image not found") from None
    except OSError as exc:
        raise DataFormatError(f"{path}: cannot read ({exc.strerror})") from None
    if len(head) < 24 or head[:8] != _PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise DataFormatError(f"{path}: not a readable PNG image (expected the PNG signature and an IHDR header)")
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def read_depth(path: str | os.PathLike[str]) -> np.ndarray:
    """Read a 16-bit millimetre depth PNG as (H, W) float32 metres along the ray, ``inf`` where 0."""
    path = Path(path)
    raw = _imread(path, cv2.IMREAD_UNCHANGED)
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise DataFormatError(f"{path}: expected a 16-bit single-channel depth PNG, got {raw.dtype} {raw.shape}")
    depth = raw.astype(np.float32) / 1000.0
    depth[raw == 0] = np.inf
    return depth


def write_depth(path: str | os.PathLike[str], depth_m: np.ndarray) -> None:
    """Write (H, W) metres (``inf`` = no hit) as uint16 millimetres; saturates at ``DEPTH_MAX_M``."""
    depth_m = np.asarray(depth_m, dtype=np.float64)
    if depth_m.ndim != 2 or np.isnan(depth_m).any() or (depth_m < 0).any():
        raise DataFormatError(f"{path}: depth must be (H, W) metres >= 0 or inf, got shape {depth_m.shape}")
    finite = np.isfinite(depth_m)
    mm = np.zeros(depth_m.shape, dtype=np.uint16)
    mm[finite] = np.clip(np.rint(depth_m[finite] * 1000.0), 1, 65535).astype(np.uint16)
    _imwrite(path, mm)


# ----------------------------------------------------------------------------- voxels


def read_bits(path: str | os.PathLike[str], grid: VoxelGrid) -> np.ndarray:
    """Read a bit-packed voxel file (``.bin``, ``.invalid``, ``.occluded``) as (X, Y, Z) bool."""
    path = Path(path)
    expected = (grid.num_voxels + 7) // 8
    data = _read_bytes(path, expected, grid, bytes_per_voxel=1 / 8)
    return np.unpackbits(np.frombuffer(data, dtype=np.uint8))[: grid.num_voxels].astype(bool).reshape(grid.shape)


def write_bits(path: str | os.PathLike[str], mask: np.ndarray) -> None:
    """Write an (X, Y, Z) bool mask packed 8 voxels a byte, most significant bit first."""
    mask = np.asarray(mask, dtype=bool)
    _write_bytes(path, np.packbits(mask.reshape(-1)).tobytes())


def read_raw_labels(path: str | os.PathLike[str], grid: VoxelGrid) -> np.ndarray:
    """Read a ``.label`` file as (X, Y, Z) uint16 raw SemanticKITTI ids."""
    path = Path(path)
    data = _read_bytes(path, 2 * grid.num_voxels, grid, bytes_per_voxel=2)
    return np.frombuffer(data, dtype="<u2").astype(np.uint16).reshape(grid.shape)


def write_raw_labels(path: str | os.PathLike[str], raw: np.ndarray) -> None:
    """Write (X, Y, Z) raw ids as uint16 little-endian."""
    raw = np.asarray(raw)
    if raw.min(initial=0) < 0 or raw.max(initial=0) > 0xFFFF:
        raise DataFormatError(f"{path}: raw label ids must fit uint16")
    _write_bytes(path, raw.astype("<u2").reshape(-1).tobytes())


def remap_labels(raw: np.ndarray, invalid: np.ndarray | None = None, *, source: str = "labels") -> np.ndarray:
    """Raw ids -> training ids (uint8) by ``learning_map``; ignored classes and invalid voxels -> 255.

    Raises:
        DataFormatError: a raw id ``learning_map`` does not know (naming ``source`` and the ids).
    """
    raw = np.asarray(raw, dtype=np.uint16)
    unknown = ~_KNOWN_RAW[raw]
    if unknown.any():
        ids = np.unique(raw[unknown])[:5].tolist()
        raise DataFormatError(
            f"{source}: unknown raw label ids {ids} (expected ids of semantic-kitti.yaml's learning_map)"
        )
    labels = _LABEL_LUT[raw]
    if invalid is not None:
        labels = np.where(np.asarray(invalid, dtype=bool), np.uint8(IGNORE), labels)
    return labels


def read_voxels(stem: str | os.PathLike[str], grid: VoxelGrid) -> np.ndarray:
    """Read ``stem.label`` and ``stem.invalid`` as (X, Y, Z) uint8 training ids, 255 = ignore."""
    stem = Path(stem)
    label_path, invalid_path = stem.with_suffix(".label"), stem.with_suffix(".invalid")
    _check_same_grid([label_path, invalid_path], grid)
    raw = read_raw_labels(label_path, grid)
    invalid = read_bits(invalid_path, grid)
    return remap_labels(raw, invalid, source=str(label_path))


def write_voxels(
    stem: str | os.PathLike[str],
    raw: np.ndarray,
    invalid: np.ndarray,
    occupancy: np.ndarray | None = None,
) -> None:
    """Write ``stem.label`` (raw ids), ``stem.invalid`` and, when given, ``stem.bin`` (scan occupancy)."""
    stem = Path(stem)
    raw, invalid = np.asarray(raw), np.asarray(invalid)
    if raw.shape != invalid.shape or raw.ndim != 3:
        raise DataFormatError(f"{stem}: labels {raw.shape} and invalid mask {invalid.shape} must be the same (X, Y, Z)")
    write_raw_labels(stem.with_suffix(".label"), raw)
    write_bits(stem.with_suffix(".invalid"), invalid)
    if occupancy is not None:
        if np.shape(occupancy) != raw.shape:
            raise DataFormatError(f"{stem}: occupancy {np.shape(occupancy)} must match labels {raw.shape}")
        write_bits(stem.with_suffix(".bin"), occupancy)


# ----------------------------------------------------------------------------- listing


def _camera(camera: str) -> str:
    if camera not in CAMERAS:
        raise ConfigError(f"camera must be one of {', '.join(CAMERAS)}, got {camera!r}")
    return camera


def image_path(root: str | os.PathLike[str], sequence: str, frame: int, camera: str = "image_2") -> Path:
    """``root/sequences/SS/<camera>/FFFFFF.png`` (``camera``: ``image_2`` or ``image_3``)."""
    return sequence_dir(root, sequence) / _camera(camera) / f"{frame_name(frame)}.png"


def depth_path(root: str | os.PathLike[str], sequence: str, frame: int, camera: str = "image_2") -> Path:
    """``root/sequences/SS/depth_2/FFFFFF.png`` for ``image_2``, ``depth_3/`` for ``image_3`` (this project)."""
    return sequence_dir(root, sequence) / _DEPTH_FOLDER[_camera(camera)] / f"{frame_name(frame)}.png"


def stereo_path(root: str | os.PathLike[str], sequence: str, frame: int) -> Path:
    """``root/sequences/SS/stereo_2/FFFFFF.png`` (this project): camera 2's depth from the stereo pair,
    in the ``depth_2`` format (``read_depth`` / ``write_depth``), written by ``reliocc stereo``."""
    return sequence_dir(root, sequence) / STEREO_FOLDER / f"{frame_name(frame)}.png"


def list_frames(root: str | os.PathLike[str], sequence: str, camera: str = "image_2") -> list[int]:
    """Sorted frame numbers of ``<camera>/*.png`` of one sequence (``image_2`` or ``image_3``)."""
    return folder_frames(sequence_dir(root, sequence), camera)


def folder_frames(sequence_folder: str | os.PathLike[str], camera: str = "image_2") -> list[int]:
    """:func:`list_frames` of a sequence folder given by its own path (wherever it lies)."""
    return _list_numbered(Path(sequence_folder) / _camera(camera), ".png")


def sequence_cameras(root: str | os.PathLike[str], sequence: str) -> list[str]:
    """The cameras of ``CAMERAS`` a sequence has: ``image_2`` when it has frames, then each other camera
    whose folder holds exactly the frames of ``image_2`` (names only; ``check_stereo_sequence`` checks sizes).
    """
    return folder_cameras(sequence_dir(root, sequence))


def folder_cameras(sequence_folder: str | os.PathLike[str]) -> list[str]:
    """:func:`sequence_cameras` of a sequence folder given by its own path (wherever it lies)."""
    seq = Path(sequence_folder)
    if not (seq / "image_2").is_dir():
        return []
    left = folder_frames(seq)
    if not left:
        return []
    return ["image_2"] + [c for c in CAMERAS[1:] if (seq / c).is_dir() and folder_frames(seq, c) == left]


def depth_folder(camera: str) -> str:
    """The folder of a camera's rendered depth inside a sequence folder (``depth_2`` / ``depth_3``, this project)."""
    return _DEPTH_FOLDER[_camera(camera)]


def check_stereo_sequence(root: str | os.PathLike[str], sequence: str, frames: Sequence[int] | None = None) -> None:
    """Check what a stage needing the right camera reads: calib P2/P3 a rectified pair, and for each of
    ``frames`` (default: every ``image_2`` frame) an ``image_3`` PNG of the same size as its ``image_2`` one.

    Raises:
        DataFormatError: one line naming the folder or file and what was expected.
    """
    check_stereo_folder(sequence_dir(root, sequence), frames)


def check_stereo_folder(sequence_folder: str | os.PathLike[str], frames: Sequence[int] | None = None) -> None:
    """:func:`check_stereo_sequence` of a sequence folder given by its own path (wherever it lies)."""
    seq = Path(sequence_folder)
    if not seq.is_dir():
        raise DataFormatError(f"{seq}: sequence folder not found")
    right = seq / "image_3"
    if not right.is_dir():
        raise DataFormatError(f"{right}: folder not found (expected the right camera's frames, image_3/FFFFFF.png "
                              "beside image_2/, as in KITTI odometry's colour download)")
    read_calib(seq / "calib.txt").stereo_baseline_m  # raises when P2 and P3 are not a rectified pair
    for frame in folder_frames(seq) if frames is None else frames:
        name = f"{frame_name(frame)}.png"
        left_size = read_image_size(seq / "image_2" / name)
        path = right / name
        if not path.is_file():
            raise DataFormatError(f"{path}: image not found (expected camera 3's frame beside image_2/{path.name})")
        size = read_image_size(path)
        if size != left_size:
            raise DataFormatError(f"{path}: {size[0]}x{size[1]} pixels, expected {left_size[0]}x{left_size[1]} "
                                  f"as image_2/{path.name}")


def list_labelled_frames(root: str | os.PathLike[str], sequence: str) -> list[int]:
    """Sorted frame numbers that have ``voxels/FFFFFF.label`` (every 5th frame in SemanticKITTI)."""
    seq = sequence_dir(root, sequence)
    if not seq.is_dir():
        raise DataFormatError(f"{seq}: sequence folder not found")
    voxels = seq / "voxels"
    if not voxels.is_dir():
        return []
    return _list_numbered(voxels, ".label")


def _list_numbered(folder: Path, suffix: str) -> list[int]:
    if not folder.is_dir():
        raise DataFormatError(f"{folder}: folder not found")
    frames = []
    for entry in os.listdir(folder):
        stem, ext = os.path.splitext(entry)
        if ext == suffix and _FRAME_RE.match(stem):
            frames.append(int(stem))
    return sorted(frames)


# ----------------------------------------------------------------------------- file helpers


def _check_same_grid(paths: list[Path], grid: VoxelGrid) -> None:
    """Raise GridMismatchError when the voxel files agree with each other on a different voxel count."""
    counts = []
    for path in paths:
        try:
            size = path.stat().st_size
        except FileNotFoundError:
            raise DataFormatError(f"{path}: voxel file not found") from None
        per_voxel = 2 if path.suffix == ".label" else 1 / 8
        counts.append(size / per_voxel)
    if len(set(counts)) == 1 and counts[0] != grid.num_voxels:
        raise GridMismatchError(
            f"{paths[0].parent / paths[0].stem}.*: files hold {int(counts[0])} voxels, expected grid "
            f"{'x'.join(map(str, grid.shape))} ({grid.num_voxels} voxels); check the dataset's grid"
        )


def _read_bytes(path: Path, expected: int, grid: VoxelGrid, *, bytes_per_voxel: float) -> bytes:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise DataFormatError(f"{path}: voxel file not found") from None
    except OSError as exc:
        raise DataFormatError(f"{path}: cannot read ({exc.strerror})") from None
    if len(data) != expected:
        what = "truncated" if len(data) < expected else "too long"
        raise DataFormatError(
            f"{path}: {what}: {len(data)} bytes, expected {expected} for grid "
            f"{'x'.join(map(str, grid.shape))} ({bytes_per_voxel:g} bytes per voxel)"
        )
    return data


def _read_text(path: Path, what: str) -> str:
    try:
        return path.read_text()
    except FileNotFoundError:
        raise DataFormatError(f"{path}: {what} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFormatError(f"{path}: cannot read {what} ({exc.__class__.__name__})") from None


def _imread(path: Path, flags: int) -> np.ndarray:
    if not path.is_file():
        raise DataFormatError(f"{path}: image not found")
    image = cv2.imread(str(path), flags)
    if image is None:
        raise DataFormatError(f"{path}: not a readable PNG image")
    return image


def _imwrite(path: str | os.PathLike[str], array: np.ndarray, compression: int = 3) -> None:
    ok, encoded = cv2.imencode(".png", array, [cv2.IMWRITE_PNG_COMPRESSION, compression])
    if not ok:
        raise DataFormatError(f"{path}: PNG encoding failed")
    _write_bytes(path, encoded.tobytes())


def _write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    with atomic_file(path) as tmp:
        tmp.write_bytes(data)


def _write_text(path: str | os.PathLike[str], text: str) -> None:
    with atomic_file(path) as tmp:
        tmp.write_text(text)
