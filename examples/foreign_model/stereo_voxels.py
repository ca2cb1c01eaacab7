"""A deliberately simple stereo-voxel SSC method: SGBM depth -> 3D points -> hits and misses per voxel.

For the current frame t and up to ``history`` previous frames s (fused through ``poses.txt``):

1. Disparity d of the rectified pair by OpenCV's semi-global matcher (grey images, left-right check).
2. Depth along camera 2's optical axis ``Z = fx B / d``, ``B = (P2[0,3] - P3[0,3]) / fx``; pixel (u, v)
   back-projects to ``X2 = Z K^-1 (u, v, 1)`` in camera 2, ``X0 = X2 - K^-1 P2[:, 3]`` in camera 0, and
   ``inv(Tr) X0`` in frame s's velodyne frame, then ``inv(Tr) inv(pose_t) pose_s Tr`` into frame t's.
3. Per fused frame, a voxel holding one of its points is a *hit*; a voxel that one of its rays (every
   ``ray_stride``-th point) crosses at least a voxel short of its point, sampled every half voxel, is a
   *miss* (a hit of the same frame wins).
4. Per voxel, with h frames hitting and m missing it, OctoMap's log-odds update from a prior of 1/3:
   ``L = log(1/2) + h log(0.7/0.3) + m log(0.4/0.6)``, clamped to [logit 0.12, logit 0.97],
   ``p_occ = 1 / (1 + exp(-L))``.
5. Each point votes for a class by its height above the ground (the mode of the points' heights) and its
   colour: near the ground green -> terrain, else road; above it green -> vegetation, below
   ``CAR_HEIGHT_M`` -> car, else building. ``q_k = (votes_k + 0.1) / (votes + 0.5)``.
6. The class distribution is ``p_empty = 1 - p_occ`` and ``p_k = p_occ q_k``; the voxel is labelled with
   its argmax (empty when ``p_empty >= max_k p_k``), ``confidence`` = that probability.

Nothing is learned; every number above is a fixed choice.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

EXTENT_M = (51.2, 51.2, 6.4)
"""SemanticKITTI's SSC volume in the velodyne frame: x 0..51.2 forward, y -25.6..25.6 left, z -2..4.4 up."""
ORIGIN_M = (0.0, -25.6, -2.0)
RULE_CLASSES = ("road", "terrain", "vegetation", "car", "building")
RAW_ID = {"empty": 0, "road": 40, "terrain": 72, "vegetation": 70, "car": 10, "building": 50}
"""SemanticKITTI raw label ids (semantic-kitti.yaml) of the classes this method can output."""
GROUND_BAND_M = 0.35
"""Points within this height of the ground are ground (road / terrain)."""
CAR_HEIGHT_M = 1.8
"""Non-green points lower than this above the ground are car, higher ones building."""
MAX_DEPTH_M = 60.0
"""Farther stereo points are dropped (the volume's far corner is 57 m away)."""
PRIOR_LOG_ODDS = float(np.log(1 / 3 / (2 / 3)))
"""An unseen voxel is occupied with probability 1/3."""
VOTE_PRIOR = 0.1
"""Pseudo-votes per class: q_k = (votes_k + 0.1) / (votes + 0.5)."""
HIT_LOG_ODDS = float(np.log(0.7 / 0.3))
"""Evidence of one frame's hit (OctoMap's default hit probability, 0.7)."""
MISS_LOG_ODDS = float(np.log(0.4 / 0.6))
"""Evidence of one frame's ray crossing the voxel (OctoMap's default miss probability, 0.4)."""
CLAMP_LOG_ODDS = (float(np.log(0.12 / 0.88)), float(np.log(0.97 / 0.03)))
"""Occupancy probability kept within [0.12, 0.97] (OctoMap's clamping thresholds)."""


@dataclass(frozen=True, slots=True)
class Camera:
    """The rectified stereo pair of one sequence, from calib.txt."""

    K: np.ndarray  # (3, 3) intrinsics of camera 2
    t2: np.ndarray  # (3,) camera 0 -> camera 2 translation, K^-1 P2[:, 3]
    baseline_m: float
    Tr: np.ndarray  # (4, 4) velodyne -> camera 0

    @classmethod
    def from_calibration(cls, calib: dict[str, np.ndarray]) -> Camera:
        P2, P3 = calib["P2"], calib["P3"]
        K = P2[:, :3].copy()
        baseline = float((P2[0, 3] - P3[0, 3]) / K[0, 0])
        if not baseline > 0:
            raise ValueError(f"calib.txt: stereo baseline (P2[0,3] - P3[0,3]) / fx = {baseline:.4g} m, expected > 0")
        return cls(K=K, t2=np.linalg.solve(K, P2[:, 3]), baseline_m=baseline, Tr=calib["Tr"])


@dataclass(frozen=True, slots=True)
class Grid:
    """The SSC voxel grid: ``shape`` voxels over ``EXTENT_M`` from ``ORIGIN_M``."""

    shape: tuple[int, int, int]

    @property
    def voxel_m(self) -> float:
        return EXTENT_M[0] / self.shape[0]

    @classmethod
    def of(cls, shape: tuple[int, int, int]) -> Grid:
        sizes = [e / n for e, n in zip(EXTENT_M, shape)]
        if any(n < 1 for n in shape) or max(sizes) - min(sizes) > 1e-9:
            raise ValueError(f"--grid {' '.join(map(str, shape))}: expected cubic voxels over 51.2 x 51.2 x 6.4 m "
                             "(256 256 32, 128 128 16, 64 64 8, ...)")
        return cls(shape=tuple(int(n) for n in shape))

    def flat_index(self, points: np.ndarray) -> np.ndarray:
        """(N,) flat C-order voxel index of (N, 3) velodyne points, -1 outside the volume."""
        ijk = np.floor((points - np.asarray(ORIGIN_M)) / self.voxel_m).astype(np.int64)
        X, Y, Z = self.shape
        i, j, k = ijk[:, 0], ijk[:, 1], ijk[:, 2]
        inside = (i.view(np.uint64) < X) & (j.view(np.uint64) < Y) & (k.view(np.uint64) < Z)  # negatives wrap
        return np.where(inside, (i * Y + j) * Z + k, -1)


def disparity(left_rgb: np.ndarray, right_rgb: np.ndarray, max_disparity_px: float) -> np.ndarray:
    """(H, W) float32 disparity in pixels of a rectified pair, NaN where the matcher found none."""
    levels = int(16 * np.ceil(max(max_disparity_px, 16.0) / 16.0))
    block = 5
    matcher = cv2.StereoSGBM_create(minDisparity=0, numDisparities=levels, blockSize=block, P1=8 * block * block,
                                    P2=32 * block * block, disp12MaxDiff=1, uniquenessRatio=10,
                                    speckleWindowSize=100, speckleRange=2, mode=cv2.STEREO_SGBM_MODE_SGBM)
    grey_left = cv2.cvtColor(left_rgb, cv2.COLOR_RGB2GRAY)
    grey_right = cv2.cvtColor(right_rgb, cv2.COLOR_RGB2GRAY)
    raw = matcher.compute(grey_left, grey_right).astype(np.float32) / 16.0
    raw[raw <= 0] = np.nan
    return raw


def frame_points(left_rgb: np.ndarray, right_rgb: np.ndarray, camera: Camera, min_depth_m: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """((N, 3) velodyne points of one frame's stereo depth, (N, 3) uint8 RGB of their pixels)."""
    fx = camera.K[0, 0]
    d = disparity(left_rgb, right_rgb, fx * camera.baseline_m / min_depth_m)
    v, u = np.nonzero(np.isfinite(d))
    z = fx * camera.baseline_m / d[v, u]
    keep = (z >= min_depth_m) & (z <= MAX_DEPTH_M)
    u, v, z = u[keep], v[keep], z[keep]
    pixels = np.stack([u, v, np.ones_like(u)], axis=0).astype(np.float64)
    cam2 = np.linalg.solve(camera.K, pixels) * z
    cam0 = cam2 - camera.t2[:, None]
    velo = np.linalg.solve(camera.Tr, np.vstack([cam0, np.ones((1, cam0.shape[1]))]))[:3].T
    return velo, left_rgb[v, u]


def camera_centre_velo(camera: Camera) -> np.ndarray:
    """(3,) camera 2's centre in the velodyne frame."""
    return np.linalg.solve(camera.Tr, np.r_[-camera.t2, 1.0])[:3]


def transform(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def free_voxels(origin: np.ndarray, points: np.ndarray, grid: Grid, stride: int) -> np.ndarray:
    """(X*Y*Z,) bool: voxels that a ray (every ``stride``-th point) crosses before its point."""
    free = np.zeros(int(np.prod(grid.shape)), dtype=bool)
    rays = points[::stride] - origin
    length = np.linalg.norm(rays, axis=1)
    order = np.argsort(-length, kind="stable")  # longest first: the rays still going are a prefix
    length = length[order]
    directions = rays[order] / length[:, None]
    step = grid.voxel_m / 2
    distance = step
    while True:  # sample every half voxel along every ray still a voxel short of its point
        alive = int(np.searchsorted(-length, -(distance + grid.voxel_m), side="left"))
        if alive == 0:
            return free
        flat = grid.flat_index(origin + directions[:alive] * distance)
        free[flat[flat >= 0]] = True
        distance += step


def class_votes(points: np.ndarray, rgb: np.ndarray, ground_z: float) -> np.ndarray:
    """(N,) index into ``RULE_CLASSES`` of each point, by height above ``ground_z`` and colour."""
    if len(points) == 0:  # a lost (black) frame matches nothing: no points, no votes
        return np.zeros(0, dtype=np.int64)
    hsv = cv2.cvtColor(rgb.reshape(-1, 1, 3), cv2.COLOR_RGB2HSV).reshape(-1, 3).astype(np.int32)
    green = (hsv[:, 0] >= 35) & (hsv[:, 0] <= 85) & (hsv[:, 1] >= 60) & (hsv[:, 2] >= 30)
    height = points[:, 2] - ground_z
    ground = height < GROUND_BAND_M
    votes = np.full(len(points), RULE_CLASSES.index("building"), dtype=np.int64)
    votes[~green & (height < CAR_HEIGHT_M)] = RULE_CLASSES.index("car")
    votes[green] = RULE_CLASSES.index("vegetation")
    votes[ground] = RULE_CLASSES.index("road")
    votes[ground & green] = RULE_CLASSES.index("terrain")
    return votes


def ground_height(points: np.ndarray) -> float:
    """The most frequent point height (0.1 m bins) in the lower half of the volume: the ground's z."""
    z = points[:, 2]
    low = z[(z > ORIGIN_M[2]) & (z < ORIGIN_M[2] + EXTENT_M[2] / 2)]
    if low.size == 0:
        return ORIGIN_M[2] + 0.25
    counts, edges = np.histogram(low, bins=np.arange(ORIGIN_M[2], ORIGIN_M[2] + EXTENT_M[2] / 2 + 1e-9, 0.1))
    return float(edges[np.argmax(counts)] + 0.05)


def predict(frames: list[tuple[np.ndarray, np.ndarray, np.ndarray]], grid: Grid, ray_stride: int
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(raw ids (X, Y, Z) uint16, confidence (X, Y, Z) float32, p_empty (X, Y, Z) float32).

    Args:
        frames: per fused frame, (camera centre (3,), points (M, 3), their RGB (M, 3) uint8), all in the
            current frame's velodyne coordinates.
    """
    n = int(np.prod(grid.shape))
    hits = np.zeros(n, dtype=np.int64)
    free = np.zeros(n, dtype=np.int64)
    per_class = np.zeros((len(RULE_CLASSES), n), dtype=np.int64)
    ground_z = ground_height(np.concatenate([pts for _, pts, _ in frames]))
    for origin, points, rgb in frames:
        flat = grid.flat_index(points)
        inside = flat >= 0
        hit = np.zeros(n, dtype=bool)
        hit[flat[inside]] = True
        hits += hit
        free += free_voxels(origin, points, grid, ray_stride) & ~hit
        np.add.at(per_class, (class_votes(points[inside], rgb[inside], ground_z), flat[inside]), 1)
    log_odds = np.clip(PRIOR_LOG_ODDS + HIT_LOG_ODDS * hits + MISS_LOG_ODDS * free, *CLAMP_LOG_ODDS)
    p_occ = 1.0 / (1.0 + np.exp(-log_odds))
    votes = per_class.sum(0)
    q = (per_class + VOTE_PRIOR) / (votes + VOTE_PRIOR * len(RULE_CLASSES))
    p_class = p_occ * q  # (K, n)
    best = p_class.argmax(0)
    p_best = p_class[best, np.arange(n)]
    p_empty = 1.0 - p_occ
    occupied = p_best > p_empty
    raw_of_rule = np.array([RAW_ID[c] for c in RULE_CLASSES], dtype=np.uint16)
    raw = np.where(occupied, raw_of_rule[best], np.uint16(RAW_ID["empty"])).astype(np.uint16)
    confidence = np.where(occupied, p_best, p_empty)
    return (raw.reshape(grid.shape), confidence.astype(np.float32).reshape(grid.shape),
            p_empty.astype(np.float32).reshape(grid.shape))
