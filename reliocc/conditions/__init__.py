"""Corrupted copies of camera frames: what an input holds, how its frames are corrupted, the trees written.

Modules (this package file imports nothing): ``sources`` (``discover`` an image, a folder or a
sequence; ``sequence_sources``: every camera of a sequence folder, each with its depth source),
``depth`` (where a depth-aware corruption's depth comes from, recorded in every record document),
``frames`` (read and corrupt frames chunk by chunk; one image and its record), ``tree`` (a
condition's tree of the val frames with their stereo depth: the ``condition@K`` stages).
The package sits above ``reliocc.data`` and ``reliocc.stereo`` and is imported by neither.
"""
