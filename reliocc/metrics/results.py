"""The report-ready result of ``OccupancyMetrics.compute()``: fractions, labelled, JSON-friendly.

Every metric is a fraction in [0, 1] (PRR in [-1, 1]) that tables multiply by 100, except the NLL
(nats) and the Brier score (in [0, 2]): ``specs.MetricSpec.unit``. NaN marks an undefined metric and
``undefined`` says why (``reliocc.atomic.write_json`` writes NaN as null).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from reliocc.metrics import formulas
from reliocc.metrics import functional as F
from reliocc.metrics.binning import ece_bin_edges
from reliocc.metrics.definitions import (
    DEFINITIONS_VERSION,
    FINE_BIN_OCTAVES,
    PROBABILITY_FLOOR,
    PROBABILITY_SUM_TOLERANCE,
    RANGE_EDGES_M,
    RANGE_NAMES,
    REPORTED_VIEWS,
    sigma_confidence_description,
)
from reliocc.metrics.specs import METRIC_SPECS, RELIS_SPECS, SPECS, MetricSpec

DESCRIPTIONS: dict[str, str] = {
    "num_voxels": "valid voxels pooled over the split (label != 255)",
    "iou": "completion IoU of occupancy (class != 0), dataset-level TP / (TP + FP + FN)",
    "precision": "occupancy precision TP / (TP + FP)",
    "recall": "occupancy recall TP / (TP + FN)",
    "miou": "SemanticKITTI mIoU: mean IoU over the semantic classes 1..C-1, a class absent from "
    "ground truth and prediction scoring 0",
    "miou_present": "mean IoU over the semantic classes present in the ground truth (not the "
    "SemanticKITTI number when a class never occurs)",
    "ece_geo": "ECE of the occupancy prediction argmax != 0 with confidence p_occ = 1 - p_empty "
    "(or p_empty when predicted empty), over valid voxels",
    "ece_sem": "ECE of the top-1 class over all valid voxels (empty included)",
    "ece_sem_occupied": "ECE of the top-1 class over ground-truth-occupied voxels",
    "prr_geo": "prediction rejection ratio of the occupancy prediction, ranked by its confidence",
    "prr_sem": "prediction rejection ratio of the top-1 class over all valid voxels",
    "prr_sem_occupied": "prediction rejection ratio of the top-1 class over ground-truth-occupied voxels",
    "sigma": f"*_sigma: PRR ranked by the model's per-voxel uncertainty, {sigma_confidence_description()}",
    "relis_comparable": "PRR as naver/relis computes it (oracle area eps^2/200, about PRR * (1 - eps)); "
    "for comparison with relis-based numbers only, over valid voxels",
}


def summarise(
    tensors: dict[str, np.ndarray],
    *,
    class_names: Sequence[str],
    ece_bins: int,
    prr_bins: int,
    curve_points: int,
    tolerance: float = PROBABILITY_SUM_TOLERANCE,
) -> dict[str, Any]:
    """Build the ``compute()`` dict from the tallies (numpy copies of ``Tallies.tensors()``).

    Every scalar of ``specs.METRIC_SPECS`` comes from ``formulas.evaluate`` on the one row of these
    tallies, the very function the bootstrap applies to its replicates.
    """
    confusion = tensors["confusion"]
    num_classes = confusion.shape[0]
    with_sigma = int(tensors["scans_with_uncertainty"])
    without_sigma = int(tensors["scans_without_uncertainty"])
    states = formulas.SumStates.single(tensors)
    computable = [s for s in (*METRIC_SPECS, *RELIS_SPECS) if s.needs != "uncertainty" or (with_sigma and not without_sigma)]
    values = formulas.evaluate(states, computable)
    undefined: dict[str, str] = {}
    result: dict[str, Any] = {
        "definitions_version": DEFINITIONS_VERSION,
        "num_voxels": int(confusion.sum()),
        "num_ignored": int(tensors["ignored"]),
        "num_scans": with_sigma + without_sigma,
    }

    def put(spec: MetricSpec, into: dict[str, Any] | None = None, key: str | None = None,
            undefined_key: str | None = None) -> None:
        if spec.needs == "uncertainty" and without_sigma:
            value = float("nan")
            reason = f"uncertainty was given for {with_sigma} of {with_sigma + without_sigma} scans only"
        else:
            value = float(values[spec.key][0])
            reason = formulas.why_undefined(states, spec) if math.isnan(value) else None
        (result if into is None else into)[key or spec.key] = value
        if reason is not None:
            undefined[undefined_key or spec.key] = reason

    for key in ("iou", "precision", "recall", "miou", "miou_present"):
        put(SPECS[key])
    iou = formulas.class_iou(confusion[None])[0]
    support = confusion.sum(1).astype(np.int64)
    semantic = range(1, num_classes)
    result["present_classes"] = [class_names[c] for c in semantic if support[c] > 0]
    result["per_class_iou"] = {class_names[c]: float(iou[c]) for c in semantic}
    result["class_voxels"] = {class_names[c]: int(support[c]) for c in range(num_classes)}

    edges = ece_bin_edges(ece_bins)
    result["reliability"] = {}
    result["rejection"] = {}
    result["error_rate"] = {}
    relis: dict[str, Any] = {"description": DESCRIPTIONS["relis_comparable"]}
    relis_specs = {s.tally_view: s for s in RELIS_SPECS}
    for view in REPORTED_VIEWS:
        ece_tally, ece_conf = (x[0] for x in states.ece_inputs(view))
        prr_tally = states.view("prr_tally", view)[0]
        put(SPECS[f"ece_{view}"])
        put(SPECS[f"prr_{view}"])
        put(relis_specs[view], relis, f"prr_{view}", f"relis_comparable.prr_{view}")
        put(relis_specs[view])
        result["reliability"][view] = F.reliability_diagram(ece_tally, ece_conf, edges)
        result["rejection"][view] = F.rejection_curves(prr_tally, curve_points)
        total = int(prr_tally.sum())
        result["error_rate"][view] = float(prr_tally[:, 0].sum() / total) if total else float("nan")
    result["relis_comparable"] = relis

    if with_sigma:
        for view in REPORTED_VIEWS:
            put(SPECS[f"prr_{view}_sigma"])
            result["rejection"][view + "_sigma"] = F.rejection_curves(states.view("prr_sigma_tally", view)[0], curve_points)

    done = set(result)
    for spec in METRIC_SPECS:  # every other metric of the table, in its order
        if spec.key not in done and (spec.needs != "uncertainty" or with_sigma):
            put(spec)
    ranged = tensors["ece_tally"][0].sum((1, 2))  # valid voxels per range slot (geo view: all valid voxels)
    result["range_voxels"] = {name: int(ranged[i]) for i, name in enumerate((*RANGE_NAMES, "unranged"))}

    result["undefined"] = undefined
    result["settings"] = {
        "num_classes": num_classes,
        "ece_bins": ece_bins,
        "ece_bin_edges": "(lo, hi], confidence 0 in the first bin",
        "prr_bins": prr_bins,
        "prr_binning": f"uniform in g(c) = c/2 + min(-log2(1 - c), {FINE_BIN_OCTAVES:g})/{2 * FINE_BIN_OCTAVES:g}; "
        "voxels in one bin (ties included) are rejected in random order",
        "probability_sum_tolerance": tolerance,
        "probability_floor": PROBABILITY_FLOOR,
        "range_bins_m": [0.0, *RANGE_EDGES_M, None],
        "uncertainty_confidence": sigma_confidence_description() if with_sigma else None,
    }
    result["descriptions"] = {**DESCRIPTIONS, **{s.key: s.description for s in METRIC_SPECS if s.key not in DESCRIPTIONS
                                                   and s.needs != "uncertainty"}}
    return result


HEADLINE_KEYS = (
    "iou", "miou", "miou_present", "precision", "recall",
    "prr_geo", "prr_sem", "prr_sem_occupied", "ece_geo", "ece_sem", "ece_sem_occupied",
    "prr_geo_sigma", "prr_sem_sigma", "prr_sem_occupied_sigma",
)


def headline_rows(result: dict[str, Any]) -> list[tuple[str, float]]:
    """(key, fraction) of the headline metrics present in ``result``, in table order."""
    return [(key, float(result[key])) for key in HEADLINE_KEYS if key in result]


def as_arrays(tensors: dict[str, Any]) -> dict[str, np.ndarray]:
    """Tensors -> numpy arrays on the CPU (float64 and int64 kept)."""
    return {name: np.asarray(t.detach().cpu().numpy()) for name, t in tensors.items()}
