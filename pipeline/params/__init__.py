"""``params.yaml``: read it, apply ``--set key.path=value`` overrides, validate the sections a command reads.

The schemas are the library's own frozen dataclasses (architecture, methods, calibrators, training,
the synthetic world, corruption levels), used as fields of small pydantic models, one module per
section (``data``, ``corruptions``, ``models``, ``calibration``, ``evaluation``). A command names
the sections it reads (``load_params(path, sets, data=DataParams, train=TrainSettings)``), so it
imports, validates and depends on exactly those; every command rejects an unknown top-level key.
A typo or a wrong value gives one line naming the file, the key and what was expected.
"""

from pipeline.params.loading import TOP_LEVEL, ParamsError, load_params, params_hash, parse_override, read_tree

__all__ = ["TOP_LEVEL", "ParamsError", "load_params", "params_hash", "parse_override", "read_tree"]
