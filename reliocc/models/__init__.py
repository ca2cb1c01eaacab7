"""Camera occupancy networks, their uncertainty heads, trivial predictors and checkpoints.

Modules (import from them directly; this package file imports nothing, so that reading a config
does not load torch): ``config`` (Architecture and the online methods), ``factory``
(``build_model``), ``occnet`` (the network), ``encoder``, ``lifting``, ``uncertainty`` (sigma
heads, generator dropout), ``trivial`` (``empty``/``prior`` predictors), ``checkpoint``
(save/load), ``outputs`` (``OccOutput``, ``VoxelOutputs``), ``initialisation``.
"""
