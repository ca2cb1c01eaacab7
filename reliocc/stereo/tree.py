"""The stereo depth of every frame a split reads, written as a SemanticKITTI-style tree, with diagnostics.

``write_stereo_tree`` reads the rectified pairs ``image_2`` / ``image_3`` of ``images_root`` (the
dataset, or a corrupted copy of its val frames), the calibration of the dataset, computes
``stereo_depth`` and writes ``out/sequences/SS/stereo_2/FFFFFF.png`` (the ``depth_2`` format:
uint16 millimetres along camera 2's rays, 0 = no depth). Each frame is scored against a reference
depth along the same rays: the rendered ``depth_2`` of the synthetic world, or on a real tree the
scan's occupied voxels (``voxels/FFFFFF.bin``, labelled frames) projected into camera 2. The
tallies add across frames, so a sequence's and a split's diagnostics are exact sums.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from reliocc.data import semantickitti as sk
from reliocc.data.grid import VoxelGrid
from reliocc.stereo.depth import stereo_depth
from reliocc.stereo.diagnostics import DepthTallies, depth_errors, summary
from reliocc.stereo.settings import StereoSettings

DIAGNOSTIC_RANGE_M = 51.2
"""Reference pixels farther than this are not scored: the SemanticKITTI grid reaches 51.2 m ahead."""
REFERENCES = ("rendered depth", "lidar voxels", "none")


def voxel_reference_depth(occupied: np.ndarray, grid: VoxelGrid, K: np.ndarray, velo_to_cam: np.ndarray,
                          shape: tuple[int, int]) -> np.ndarray:
    """Distance along camera rays to the nearest occupied voxel centre projected into each pixel.

    Args:
        occupied: (X, Y, Z) bool scan occupancy (``voxels/*.bin``) on ``grid``.
        K: (3, 3) intrinsics; velo_to_cam: (4, 4) velodyne -> camera.
        shape: (H, W) of the image.

    Returns:
        (H, W) float32 metres, ``inf`` where no voxel projects (a sparse reference).
    """
    centres = grid.centres()[occupied].astype(np.float64)
    cam = centres @ velo_to_cam[:3, :3].T + velo_to_cam[:3, 3]
    ahead = cam[:, 2] > 0.1
    cam = cam[ahead]
    pix = cam @ K.T
    u = np.rint(pix[:, 0] / pix[:, 2]).astype(np.int64)
    v = np.rint(pix[:, 1] / pix[:, 2]).astype(np.int64)
    h, w = shape
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    out = np.full(h * w, np.inf)
    np.minimum.at(out, v[inside] * w + u[inside], np.linalg.norm(cam[inside], axis=1))
    return out.reshape(h, w).astype(np.float32)


@dataclass(kw_only=True)
class StereoTree:
    """What ``write_stereo_tree`` computed: frames per sequence and their tallies against the reference."""

    reference: str
    frames: dict[str, int] = field(default_factory=dict)
    tallies: dict[str, DepthTallies] = field(default_factory=dict)

    def document(self, condition: str, settings: StereoSettings) -> dict:
        """The diagnostics JSON: per sequence and in total, coverage / median relative error / within 5 %."""
        total = sum(self.tallies.values(), DepthTallies.empty())
        return {
            "condition": condition,
            "reference": self.reference,
            "max_range_m": DIAGNOSTIC_RANGE_M,
            "settings": asdict(settings),
            "frames": sum(self.frames.values()),
            "total": summary(total),
            "sequences": {seq: {"frames": self.frames[seq], **summary(t), "tallies": t.to_dict()}
                          for seq, t in self.tallies.items()},
        }


def _reference(calib_root: Path, sequence: str, frame: int, calib: sk.Calib, grid: VoxelGrid,
               shape: tuple[int, int]) -> tuple[str, np.ndarray | None]:
    rendered = sk.depth_path(calib_root, sequence, frame)
    if rendered.is_file():
        return REFERENCES[0], sk.read_depth(rendered)
    scan = sk.sequence_dir(calib_root, sequence) / "voxels" / f"{sk.frame_name(frame)}.bin"
    if scan.is_file():
        occupied = sk.read_bits(scan, grid)
        return REFERENCES[1], voxel_reference_depth(occupied, grid, calib.K2, calib.velo_to_cam2, shape)
    return REFERENCES[2], None


def write_stereo_tree(
    images_root: Path,
    calib_root: Path,
    frames: Mapping[str, Sequence[int]],
    out: Path,
    settings: StereoSettings,
    *,
    grid: VoxelGrid,
) -> StereoTree:
    """Compute and write the stereo depth of ``frames`` ({sequence: frames}) into ``out`` (not atomic:
    the caller writes into a temporary folder it renames when complete).

    Args:
        images_root: tree holding ``sequences/SS/image_2`` and ``image_3`` of those frames.
        calib_root: the dataset tree (``calib.txt``; ``depth_2/`` or ``voxels/`` for the reference).
        grid: the stored voxel grid (the LiDAR reference of a real tree).

    Raises:
        DataFormatError: a missing or malformed ``image_3`` frame, a calib whose P3 is not a
            rectified partner of P2 (one line naming the file).
    """
    result = StereoTree(reference=REFERENCES[2])
    kinds = set()
    for sequence, wanted in frames.items():
        sk.check_stereo_sequence(images_root, sequence, wanted)
        calib = sk.read_calib(sk.sequence_dir(calib_root, sequence) / "calib.txt")
        baseline = calib.stereo_baseline_m
        tallies = DepthTallies.empty()
        for frame in wanted:
            left = sk.read_image(sk.image_path(images_root, sequence, frame))
            right = sk.read_image(sk.image_path(images_root, sequence, frame, "image_3"))
            depth, valid = stereo_depth(left, right, calib.K2, baseline, settings)
            sk.write_depth(sk.stereo_path(out, sequence, frame), depth)
            kind, reference = _reference(calib_root, sequence, frame, calib, grid, depth.shape)
            if reference is not None:
                kinds.add(kind)
                tallies = tallies + depth_errors(depth, valid, reference, DIAGNOSTIC_RANGE_M)
        result.frames[sequence] = len(wanted)
        result.tallies[sequence] = tallies
    if kinds:
        result.reference = " + ".join(k for k in REFERENCES if k in kinds)
    return result
