"""Classical stereo depth for the occupancy models: OpenCV StereoSGBM on rectified ``image_2`` / ``image_3``.

``stereo_depth(left, right, K, baseline_m, settings)`` gives the left camera's depth along each
pixel's ray (the project's depth convention, like ``depth_2``), ``inf`` / invalid where the matcher
found nothing or the depth is out of ``[min_depth_m, max_depth_m]``. ``depth_errors`` / ``summary``
score a depth map against a dense or sparse reference with tallies that add across frames;
``depth_preview`` colours one. Definitions and measurements: ``docs/stereo.md``.
"""

from reliocc.stereo.depth import stereo_depth
from reliocc.stereo.diagnostics import DepthTallies, depth_errors, summary
from reliocc.stereo.geometry import depth_from_disparity, ray_lengths
from reliocc.stereo.matcher import disparity
from reliocc.stereo.preview import depth_preview
from reliocc.stereo.settings import MODES, StereoSettings, check_depth_range, depth_reach_m

__all__ = [
    "MODES",
    "DepthTallies",
    "StereoSettings",
    "check_depth_range",
    "depth_errors",
    "depth_from_disparity",
    "depth_preview",
    "depth_reach_m",
    "disparity",
    "ray_lengths",
    "stereo_depth",
    "summary",
]
