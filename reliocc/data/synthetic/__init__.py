"""The embedded driving world: procedural streets written as a SemanticKITTI tree (the default dataset).

``generate_dataset(out, SyntheticConfig(...), workers=N)`` writes the tree and returns its manifest.
Modules, one concept each: ``config`` (parameters, seeds), ``boxes`` (the lattice box primitive),
``objects`` (vehicles, people, trees, ...), ``layout`` (street cross-section and ground), ``street``
(placing everything), ``world`` (the scene of a sequence), ``raycast`` (exact ray casting),
``textures``, ``render`` (camera images and depth), ``lidar`` (scans and observed voxels),
``labels`` (voxel ground truth), ``rig`` (KITTI calibration), ``writer`` (the tree and manifest).
"""

from reliocc.data.synthetic.config import SPLITS, SyntheticConfig
from reliocc.data.synthetic.writer import generate_dataset

__all__ = ["SPLITS", "SyntheticConfig", "generate_dataset"]
