"""Data: the SemanticKITTI format, label downsampling, samples for the models, the synthetic world.

Modules: ``grid`` (VoxelGrid), ``semantickitti`` (readers and writers of the real format),
``downsample`` (the 1:N label rule), ``camera`` (resizing intrinsics), ``dataset``
(OccupancyDataset, Sample, Batch, collate_samples), ``manifest`` (dataset folders, resolve_tree,
splits_for), ``preview`` (pictures of a dataset), ``synthetic`` (the embedded street world).
See docs/dataset.md.
"""
