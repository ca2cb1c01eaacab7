"""Camera occupancy networks, their uncertainty heads, trivial predictors and checkpoints.

Public API: ``build_model``, ``OccupancyNet``, ``OccOutput``, ``VoxelOutputs``,
``save_checkpoint``, ``load_checkpoint``, ``fit_prior``, ``ONLINE_MODELS``, ``TRIVIAL_MODELS``.
"""

from reliocc.models.checkpoint import data_fingerprint, file_sha256, load_checkpoint, manifest_hash, read_checkpoint, save_checkpoint
from reliocc.models.config import DEFAULT_METHODS, Architecture, Method, parse_method
from reliocc.models.factory import ONLINE_MODELS, build_model
from reliocc.models.initialisation import init_parameters
from reliocc.models.occnet import OccupancyNet
from reliocc.models.outputs import OccOutput, VoxelOutputs
from reliocc.models.trivial import TRIVIAL_MODELS, EmptyPredictor, PriorPredictor, fit_prior, location_log_prior, voxel_class_counts

__all__ = [
    "Architecture", "DEFAULT_METHODS", "EmptyPredictor", "Method", "ONLINE_MODELS", "OccOutput",
    "OccupancyNet", "PriorPredictor", "TRIVIAL_MODELS", "VoxelOutputs", "build_model", "data_fingerprint", "file_sha256",
    "fit_prior", "init_parameters", "load_checkpoint", "location_log_prior", "voxel_class_counts", "manifest_hash", "parse_method", "read_checkpoint",
    "save_checkpoint",
]
