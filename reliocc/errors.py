"""Errors raised by the reliocc library.

    ReliOccError(Exception)
    ├── DataFormatError(ValueError)     a file of the SemanticKITTI tree is missing, truncated or wrong
    │   └── GridMismatchError           a voxel grid differs from the one the caller expected
    ├── ConfigError(ValueError)         a value handed to the library is out of its domain
    ├── CheckpointError(ValueError)     a checkpoint does not match the model config or the data
    ├── MetricInputError(ValueError)    NaN/inf, unnormalised probabilities, bad labels or shapes
    ├── TrainingDiverged(FloatingPointError)  the training loss became NaN or infinite
    └── OutputError(ValueError)         an output that would overwrite an input or a folder reliocc did not
                                        write, or that cannot be written

Each message names the file, key or value and says what was expected. The command line turns
any of them into one line on stderr and exit code 1.
"""

from __future__ import annotations


class ReliOccError(Exception):
    """Base class of every error the library raises on purpose."""


class DataFormatError(ReliOccError, ValueError):
    """A dataset file is missing, truncated, of the wrong size or holds an unexpected value."""


class GridMismatchError(DataFormatError):
    """A voxel grid does not match the grid the caller said to expect."""


class ConfigError(ReliOccError, ValueError):
    """A configuration value given to the library is invalid."""


class CheckpointError(ReliOccError, ValueError):
    """A checkpoint cannot be used with the given model configuration or dataset."""


class MetricInputError(ReliOccError, ValueError):
    """Inputs to a metric are malformed (non-finite, unnormalised, out-of-range labels, shapes)."""


class OutputError(ReliOccError, ValueError):
    """An output path that is (or lies inside, or holds) an input, would replace a folder reliocc did
    not write, or cannot be written; raised before any work is done."""


class TrainingDiverged(ReliOccError, FloatingPointError):
    """The training loss became NaN or infinite."""
