"""The embedded driving world: procedural streets written as a SemanticKITTI tree (the default dataset).

``writer.generate_dataset(out, config.SyntheticConfig(...), workers=N)`` writes the tree and
returns its manifest. Modules, one concept each: ``config`` (parameters, seeds), ``boxes`` (the
lattice box primitive), ``objects`` (vehicles, people, trees, ...), ``layout`` (street
cross-section and ground), ``street`` (placing everything), ``world`` (the scene of a sequence),
``raycast`` (exact ray casting), ``textures``, ``render`` (camera images and depth), ``lidar``
(scans and observed voxels), ``labels`` (voxel ground truth), ``rig`` (KITTI calibration),
``writer`` (the tree and manifest). This package file imports nothing, so that reading the
configuration does not load the generator.
"""
