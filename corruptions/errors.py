"""Errors raised by the corruptions package (it imports neither reliocc nor pipeline).

    CorruptionError(Exception)
    ├── UnknownCorruption(KeyError)     a corruption name not in the registry
    ├── BadSeverity(ValueError)         a severity not defined for that corruption
    ├── BadParameter(ValueError)        a severity table value out of its domain, a bad seed or key
    ├── BadImage(ValueError)            wrong dtype, not a frame sequence, depth of the wrong size, unreadable
    └── BadRecord(ValueError)           a parameter record that is malformed or does not fit the frames

Each message is one line naming the value and what was expected.
"""

from __future__ import annotations


class CorruptionError(Exception):
    """Base class of every error the corruptions package raises on purpose."""


class UnknownCorruption(CorruptionError, KeyError):
    """A corruption name that the registry does not hold."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class BadSeverity(CorruptionError, ValueError):
    """A severity that is not defined for the corruption."""


class BadParameter(CorruptionError, ValueError):
    """A value of a severity table (or a seed, sequence id, frame index) outside its domain."""


class BadImage(CorruptionError, ValueError):
    """Frames or depth of the wrong dtype or shape, or an image that cannot be read."""


class BadRecord(CorruptionError, ValueError):
    """A sampled parameter record that is malformed or does not match the frames it is applied to."""
