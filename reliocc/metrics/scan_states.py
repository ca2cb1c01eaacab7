"""Every scan's metric tallies, kept apart so that any resampling of the scans recombines them
exactly (``reliocc.metrics.bootstrap``), and their deterministic ``.npz`` files.

Shapes: S scans, C classes, M ECE bins, K PRR bins, 3 views (``definitions.VIEWS``).
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reliocc.atomic import atomic_file
from reliocc.errors import ConfigError, DataFormatError, MetricInputError
from reliocc.metrics.definitions import DEFINITIONS_VERSION, RANGE_SLOTS, VIEWS

FORMAT_VERSION = "reliocc-scan-states-2"
"""Written into every states file; ``read_states`` refuses any other (version 1 files lack the NLL,
Brier, class-wise and range tallies: evaluate again)."""

TALLY_KEYS = (
    "confusion", "ignored", "ece_tally", "ece_confidence", "prr_tally", "prr_sigma_tally",
    "nll_sum", "brier_sum", "classwise_tally", "classwise_confidence",
)
FINE_BIN_KEYS = ("prr_tally", "prr_sigma_tally")
"""The tallies over the fine confidence bins, coarsened together."""
_FILE_KEYS = ("format_version", "definitions_version", "scans", "streets", *TALLY_KEYS, "with_uncertainty")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # fixed entry timestamps: identical states give identical bytes


def coarsen_fine_bins(state: Mapping[str, np.ndarray], bins: int) -> dict[str, np.ndarray]:
    """A copy of a tallies dict (``results.as_arrays(Tallies.tensors())`` or ``ScanStates`` arrays) with
    every fine-bin tally (``FINE_BIN_KEYS``) coarsened to ``bins`` (``coarsen_prr``)."""
    out = dict(state)
    for key in FINE_BIN_KEYS:
        out[key] = coarsen_prr(np.asarray(state[key]), bins)
    return out


def coarsen_prr(tally: np.ndarray, bins: int) -> np.ndarray:
    """(..., K_fine, 2) PRR tally -> (..., bins, 2) by summing consecutive groups of K_fine / bins bins.

    Fine bins are ordered by increasing confidence, so the coarse ones are too; totals are kept, and
    the PRR moves by at most max_b n_b / (N - E) (n_b voxels in a coarse bin, E errors of N).
    """
    tally = np.asarray(tally)
    if tally.ndim < 2 or tally.shape[-1] != 2:
        raise MetricInputError(f"PRR tally must have shape (..., K, 2); got {tally.shape}")
    fine = tally.shape[-2]
    if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 2 or fine % bins:
        raise ConfigError(f"prr bins must be an integer >= 2 dividing the {fine} fine bins; got {bins!r}")
    return tally.reshape(*tally.shape[:-2], int(bins), fine // int(bins), 2).sum(-2)


def _frozen(value: object, name: str, dtype: type, shape: tuple[int | None, ...]) -> np.ndarray:
    """A read-only copy of ``value`` after checking its dtype and shape (None = any size)."""
    if not isinstance(value, np.ndarray) or value.dtype != dtype:
        got = value.dtype if isinstance(value, np.ndarray) else type(value).__name__
        raise MetricInputError(f"ScanStates.{name} must be a numpy {np.dtype(dtype)} array; got {got}")
    if value.ndim != len(shape) or any(e is not None and e != g for e, g in zip(shape, value.shape)):
        want = "(" + ", ".join("*" if e is None else str(e) for e in shape) + ")"
        raise MetricInputError(f"ScanStates.{name} must have shape {want}; got {value.shape}")
    if dtype is np.int64 and value.size and value.min() < 0:
        raise MetricInputError(f"ScanStates.{name} holds negative counts")
    out = np.array(value, copy=True, order="C")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class ScanStates:
    """Per-scan sufficient statistics of one (model, condition): the ``Tallies`` with a leading scan axis.

    Attributes:
        scans: S scan ids (e.g. "08/000010"), unique.
        streets: S street (sequence) ids, the street of each scan.
        confusion: (S, C, C) int64 [gt, prediction] counts.
        ignored: (S,) int64 voxels labelled ignore.
        ece_tally: (S, 3, 4, M, 2) int64 [view, range slot, ECE bin, wrong/right].
        ece_confidence: (S, 3, 4, M, 2) int64 confidence sums as the two fixed-point words of ``Tallies``.
        prr_tally: (S, 3, K, 2) int64 [view, PRR bin, wrong/right], increasing confidence.
        prr_sigma_tally: (S, 3, K, 2) int64 the same ranked by the learned uncertainty (zeros if none).
        nll_sum, brier_sum: (S, 3) int64 per-view score sums (units 2^-24).
        classwise_tally: (S, 2, C, M, 2) int64; classwise_confidence: (S, 2, C, M) int64.
        with_uncertainty: (S,) bool, all True or all False.
    Arrays are read-only copies.
    """

    scans: tuple[str, ...]
    streets: tuple[str, ...]
    confusion: np.ndarray
    ignored: np.ndarray
    ece_tally: np.ndarray
    ece_confidence: np.ndarray
    prr_tally: np.ndarray
    prr_sigma_tally: np.ndarray
    nll_sum: np.ndarray
    brier_sum: np.ndarray
    classwise_tally: np.ndarray
    classwise_confidence: np.ndarray
    with_uncertainty: np.ndarray

    def __post_init__(self) -> None:
        scans, streets = tuple(self.scans), tuple(self.streets)
        if not scans or not all(isinstance(s, str) and s for s in scans + streets):
            raise MetricInputError("ScanStates.scans and .streets must be non-empty strings, at least one scan")
        if len(streets) != len(scans):
            raise MetricInputError(f"ScanStates has {len(scans)} scans but {len(streets)} streets; expected one street per scan")
        if len(set(scans)) != len(scans):
            raise MetricInputError("ScanStates.scans must be unique; got a repeated scan id")
        count = len(scans)
        if not isinstance(self.confusion, np.ndarray) or self.confusion.ndim != 3:
            raise MetricInputError("ScanStates.confusion must be an (S, C, C) int64 array")
        classes = self.confusion.shape[1]
        ece = self.ece_tally.shape[3] if getattr(self.ece_tally, "ndim", 0) == 5 else None
        prr = self.prr_tally.shape[2] if getattr(self.prr_tally, "ndim", 0) == 4 else None
        views, slots = len(VIEWS), RANGE_SLOTS
        for name, dtype, shape in (
            ("confusion", np.int64, (count, classes, classes)),
            ("ignored", np.int64, (count,)),
            ("ece_tally", np.int64, (count, views, slots, ece, 2)),
            ("ece_confidence", np.int64, (count, views, slots, ece, 2)),
            ("prr_tally", np.int64, (count, views, prr, 2)),
            ("prr_sigma_tally", np.int64, (count, views, prr, 2)),
            ("nll_sum", np.int64, (count, views)),
            ("brier_sum", np.int64, (count, views)),
            ("classwise_tally", np.int64, (count, 2, classes, ece, 2)),
            ("classwise_confidence", np.int64, (count, 2, classes, ece)),
            ("with_uncertainty", np.bool_, (count,)),
        ):
            object.__setattr__(self, name, _frozen(getattr(self, name), name, dtype, shape))
        if classes < 2 or self.ece_bins < 1 or self.prr_bins < 2:
            raise MetricInputError(f"ScanStates needs C >= 2, M >= 1, K >= 2; got {classes}, {self.ece_bins}, {self.prr_bins}")
        if self.with_uncertainty.any() and not self.with_uncertainty.all():
            raise MetricInputError("ScanStates mixes scans with and without an uncertainty; expected all or none")
        object.__setattr__(self, "scans", scans)
        object.__setattr__(self, "streets", streets)

    @property
    def num_scans(self) -> int:
        return len(self.scans)

    @property
    def num_classes(self) -> int:
        return self.confusion.shape[1]

    @property
    def ece_bins(self) -> int:
        return self.ece_tally.shape[3]

    @property
    def prr_bins(self) -> int:
        return self.prr_tally.shape[2]

    @property
    def has_uncertainty(self) -> bool:
        return bool(self.with_uncertainty.all())

    @property
    def has_range(self) -> bool:
        """Whether every valid voxel of every scan came with its range (``ece_by_range_*`` defined)."""
        return not bool(self.ece_tally[:, 0, RANGE_SLOTS - 1].any())

    @classmethod
    def from_tallies(
        cls,
        tallies: Sequence[Mapping[str, np.ndarray]],
        scans: Sequence[str],
        streets: Sequence[str],
        *,
        prr_bins: int | None = None,
    ) -> ScanStates:
        """States from one ``results.as_arrays(Tallies.tensors())`` dict per scan (each of one scan),
        the PRR tallies coarsened to ``prr_bins`` (None keeps them)."""
        if not tallies or len(tallies) != len(scans):
            raise MetricInputError(f"got {len(tallies)} tallies for {len(scans)} scans; expected one per scan, at least one")
        columns: dict[str, list[np.ndarray]] = {key: [] for key in TALLY_KEYS}
        flags = []
        for scan, tally in zip(scans, tallies):
            missing = [k for k in (*TALLY_KEYS, "scans_with_uncertainty", "scans_without_uncertainty") if k not in tally]
            if missing:
                raise MetricInputError(f"tallies of scan {scan!r} lack {', '.join(missing)}")
            with_u, without_u = int(tally["scans_with_uncertainty"]), int(tally["scans_without_uncertainty"])
            if with_u + without_u != 1:
                raise MetricInputError(f"tallies of scan {scan!r} count {with_u + without_u} scans; expected exactly 1")
            flags.append(with_u == 1)
            for key in TALLY_KEYS:
                value = np.asarray(tally[key])
                if value.dtype.kind not in "iu":
                    raise MetricInputError(f"tallies of scan {scan!r}: {key} must be integer; got {value.dtype}")
                columns[key].append(value)
        try:
            arrays = {key: np.stack(values).astype(np.int64, copy=False) for key, values in columns.items()}
        except ValueError as error:
            raise MetricInputError(f"per-scan tallies differ in shape: {error}") from None
        if prr_bins is not None:
            arrays = coarsen_fine_bins(arrays, prr_bins)
        return cls(tuple(scans), tuple(streets), with_uncertainty=np.array(flags, dtype=bool), **arrays)

    def summed(self, weights: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The count-weighted (default: plain) sum over scans, as a ``Tallies.tensors()``-like dict for
        ``results.summarise``; weights (S,) non-negative integers."""
        w = np.ones(self.num_scans, np.int64) if weights is None else check_counts(self, np.asarray(weights)[None])[0]
        out = {key: np.tensordot(w, getattr(self, key), axes=1) for key in TALLY_KEYS}
        out["scans_with_uncertainty"] = np.int64(w[self.with_uncertainty].sum())
        out["scans_without_uncertainty"] = np.int64(w[~self.with_uncertainty].sum())
        return out

    def take(self, index: Sequence[int] | np.ndarray) -> ScanStates:
        """The states of scans ``index`` (positions), in that order, e.g. to reorder or subset."""
        index = np.asarray(index, dtype=np.int64)
        return ScanStates(
            tuple(self.scans[i] for i in index),
            tuple(self.streets[i] for i in index),
            **{key: getattr(self, key)[index] for key in (*TALLY_KEYS, "with_uncertainty")},
        )


def write_states(path: str | Path, states: ScanStates) -> None:
    """Write ``states`` to a compressed ``.npz`` atomically; identical states give identical bytes
    (fixed zip entry dates and order, npy format 1.0, deflate level 6)."""
    arrays = {
        "format_version": np.array(FORMAT_VERSION),
        "definitions_version": np.array(DEFINITIONS_VERSION),
        "scans": np.array(states.scans, dtype=str),
        "streets": np.array(states.streets, dtype=str),
        **{key: getattr(states, key) for key in (*TALLY_KEYS, "with_uncertainty")},
    }
    with atomic_file(path) as tmp:
        with zipfile.ZipFile(tmp, "w") as archive:
            for key in _FILE_KEYS:
                buffer = io.BytesIO()
                np.lib.format.write_array(buffer, arrays[key], version=(1, 0), allow_pickle=False)
                info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_DATE)
                info.external_attr = 0o644 << 16
                archive.writestr(info, buffer.getvalue(), compress_type=zipfile.ZIP_DEFLATED, compresslevel=6)


def read_states(path: str | Path) -> ScanStates:
    """Read a file of ``write_states``; DataFormatError (naming the file) if it is missing, of another
    format or definitions version, lacks a key or holds a wrong shape or dtype."""
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        raise DataFormatError(f"{path}: not a readable bootstrap states file ({error})") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise DataFormatError(f"{path}: not a bootstrap states file (a single array, expected an .npz archive)")
    with data:
        missing = [key for key in _FILE_KEYS if key not in data.files]
        if missing:
            raise DataFormatError(f"{path}: bootstrap states lack key {missing[0]!r}")
        try:
            arrays = {key: data[key] for key in _FILE_KEYS}
        except (OSError, ValueError, zipfile.BadZipFile) as error:
            raise DataFormatError(f"{path}: unreadable entry in bootstrap states ({error})") from None
    for key, expected in (("format_version", FORMAT_VERSION), ("definitions_version", DEFINITIONS_VERSION)):
        if arrays[key].shape != () or str(arrays[key]) != expected:
            raise DataFormatError(f"{path}: {key} is {arrays[key]!s}; expected {expected}")
    for key in ("scans", "streets"):
        if arrays[key].dtype.kind != "U" or arrays[key].ndim != 1:
            raise DataFormatError(f"{path}: {key} must be a 1-d string array; got {arrays[key].dtype} {arrays[key].shape}")
    try:
        return ScanStates(
            tuple(str(s) for s in arrays["scans"]),
            tuple(str(s) for s in arrays["streets"]),
            **{key: arrays[key] for key in (*TALLY_KEYS, "with_uncertainty")},
        )
    except MetricInputError as error:
        raise DataFormatError(f"{path}: {error}") from None


def check_counts(states: ScanStates, counts: np.ndarray) -> np.ndarray:
    """``counts`` as an (R, S) non-negative int64 array for ``states`` (ConfigError otherwise)."""
    counts = np.asarray(counts)
    if counts.ndim != 2 or counts.shape[1] != states.num_scans or counts.dtype.kind not in "iu":
        raise ConfigError(f"counts must be an (R, {states.num_scans}) integer array; got {counts.dtype} {counts.shape}")
    if counts.size and counts.min() < 0:
        raise ConfigError("counts must be non-negative")
    return counts.astype(np.int64, copy=False)
