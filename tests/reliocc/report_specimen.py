"""Made-up per-run files in the contract's format, for tests and for previewing the report layout.

The numbers are plausible (an occupancy network's IoU near 40 %, ECE of a few percent, curves that
agree with their PRR) but random: they are never results. Every draw comes from the given
``numpy.random.Generator``.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from reliocc.atomic import write_json
from reliocc.classes import CLASS_NAMES, IGNORE
from reliocc.report.catalog import Roles
from corruptions.registry import CLEAN, parse_condition

SPECIMEN_ROLES = Roles(
    online=("baseline", "hau", "dul", "mcd", "reliocc", "reliocc_abs", "reliocc_rel"),
    offline=("temps", "diris", "metac", "depts", "reliocc_cal", "reliocc_cal_scale", "reliocc_cal_abs", "reliocc_cal_rel",
             "reliocc_cal_noaffine"),
    references=("empty", "prior"),
)
"""Every name the paper's tables use, in params.yaml's roles (what ``ReportSettings.roles`` gives)."""
ECE_BINS = 15
REJECTION_POINTS = 101


def _reliability(rng: np.random.Generator, ece: float) -> dict:
    edges = np.linspace(0.0, 1.0, ECE_BINS + 1)
    count = rng.integers(0, 2000, ECE_BINS) * (np.arange(ECE_BINS) >= 2)
    count[-1] = rng.integers(20000, 40000)
    centre = (edges[:-1] + edges[1:]) / 2
    conf = np.clip(centre + rng.uniform(-0.02, 0.02, ECE_BINS), 0.0, 1.0)
    acc = np.clip(conf - ece * rng.uniform(0.5, 1.5, ECE_BINS), 0.0, 1.0)
    empty = count == 0
    return {
        "bin_lower": edges[:-1].tolist(),
        "bin_upper": edges[1:].tolist(),
        "count": count.astype(int).tolist(),
        "mean_confidence": [None if e else float(c) for e, c in zip(empty, conf)],
        "accuracy": [None if e else float(a) for e, a in zip(empty, acc)],
    }


def _rejection(error_rate: float, prr: float) -> dict:
    r = np.linspace(0.0, 1.0, REJECTION_POINTS)
    random = error_rate * (1.0 - r)
    oracle = np.maximum(error_rate - r, 0.0)
    model = oracle + (random - oracle) * (1.0 - prr)
    return {"rejected_fraction": r.tolist(), "model": model.tolist(), "random": random.tolist(), "oracle": oracle.tolist()}


def specimen_metrics(rng: np.random.Generator, *, strength: float = 1.0) -> dict:
    """One ``OccupancyMetrics.compute()``-shaped dict; ``strength`` < 1 degrades it (a corruption)."""
    per_class = {name: float(rng.uniform(0.02, 0.6) * strength) for name in CLASS_NAMES}
    per_class["empty"] = float(rng.uniform(0.85, 0.95))
    present = [n for n in CLASS_NAMES[1:] if rng.uniform() < 0.8]
    for name in CLASS_NAMES[1:]:
        if name not in present:
            per_class[name] = 0.0
    miou = float(np.mean([per_class[n] for n in CLASS_NAMES[1:]]))
    metrics = {
        "definitions_version": "specimen",
        "num_voxels": int(rng.integers(100_000, 200_000)),
        "iou": float(rng.uniform(0.3, 0.5) * strength),
        "precision": float(rng.uniform(0.4, 0.7)),
        "recall": float(rng.uniform(0.4, 0.7)),
        "miou": miou,
        "miou_present": float(np.mean([per_class[n] for n in present])) if present else 0.0,
        "present_classes": present,
        "per_class_iou": per_class,
        "undefined": {},
        "reliability": {},
        "rejection": {},
    }
    for view in ("geo", "sem", "sem_occupied"):
        ece = float(rng.uniform(0.01, 0.08) / strength)
        prr = float(rng.uniform(0.3, 0.6) * strength)
        metrics[f"ece_{view}"] = ece
        metrics[f"prr_{view}"] = prr
        metrics["reliability"][view] = _reliability(rng, ece)
        metrics["rejection"][view] = _rejection(float(rng.uniform(0.05, 0.3)), prr)
    for view in ("geo", "sem", "sem_occupied"):  # the field's metrics, drawn after the paper's (their draws unchanged)
        ece, prr = metrics[f"ece_{view}"], metrics[f"prr_{view}"]
        aurc = float(rng.uniform(0.02, 0.15) / strength)
        metrics.update({
            f"nll_{view}": float(rng.uniform(0.1, 0.9) / strength),
            f"brier_{view}": float(rng.uniform(0.05, 0.5) / strength),
            f"ece_adaptive_{view}": float(ece * rng.uniform(0.8, 1.2)),
            f"prr_relis_{view}": float(prr * rng.uniform(0.7, 0.95)),
            f"auroc_{view}": float(rng.uniform(0.7, 0.9) * strength ** 0.5),
            f"fpr95_{view}": float(min(1.0, rng.uniform(0.4, 0.8) / strength)),
            f"aurc_{view}": aurc,
            f"eaurc_{view}": float(aurc * rng.uniform(0.2, 0.5)),
            **{f"ece_by_range_{r}_{view}": float(ece * rng.uniform(0.6, 1.6)) for r in ("0_20", "20_35", "35_inf")},
        })
        if view != "geo":
            metrics[f"ece_classwise_{view}"] = float(rng.uniform(0.005, 0.03) / strength)
    return metrics


IMAGES_SHARE = 0.2
"""In the specimen world a corruption's loss is mostly its depth's: ``<c>@clean-stereo`` (corrupted images, clean
depth) loses this share of it, ``<c>@clean-images`` (clean images, corrupted depth) the rest."""


def _strength(condition: str) -> float:
    from reliocc.layout import CLEAN_STEREO, variant_of

    variant = variant_of(condition)
    if variant is not None:
        loss = 1.0 - _strength(variant[0])
        return 1.0 - loss * (IMAGES_SHARE if variant[1] == CLEAN_STEREO else 1.0 - IMAGES_SHARE)
    severity = parse_condition(condition)[1]
    return {"none": 1.0, "weak": 0.9, "strong": 0.75}.get(severity, 0.8)


def write_specimen_runs(
    metrics_dir: Path, models: Sequence[str], conditions: Sequence[str], rng: np.random.Generator
) -> dict[tuple[str, str], dict]:
    """Write ``metrics_dir/<condition>/<model>.json`` for every pair; returns the documents written."""
    written = {}
    for model in models:
        for condition in conditions:
            doc = {
                "model": model,
                "condition": condition,
                "metrics": specimen_metrics(rng, strength=_strength(condition) if condition != CLEAN else 1.0),
                "run": {"checkpoint_sha256": "0" * 64, "num_samples": 4, "device": "cpu", "mc_samples": 1,
                        "calibrator": None},
            }
            write_json(metrics_dir / condition / f"{model}.json", doc)
            written[(model, condition)] = doc
    return written


def write_specimen_train_log(
    path: Path, terms: Sequence[str], epochs: int, rng: np.random.Generator, *, val: bool = True
) -> None:
    """A decreasing per-epoch loss CSV: ``epoch`` (from 1), ``loss``, ``terms``, ``lr``, ``val_iou`` and
    ``val_miou`` (rising; blank cells when ``val`` is False, as ``val_every: 0`` writes them)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["epoch", "loss", *terms, "lr", "val_iou", "val_miou"])
        start = rng.uniform(1.0, 3.0, len(terms))
        for epoch in range(1, epochs + 1):
            values = start * np.exp(-0.3 * epoch) * rng.uniform(0.95, 1.05, len(terms))
            scores = [0.6 - 0.3 * np.exp(-0.5 * epoch), 0.2 - 0.1 * np.exp(-0.5 * epoch)] if val else ["", ""]
            writer.writerow([epoch, float(values.sum()), *map(float, values), 0.002, *scores])


def write_specimen_stereo(
    folder: Path, conditions: Sequence[str], rng: np.random.Generator, *, lost: Sequence[str] = ("frame_drop",)
) -> dict[str, dict]:
    """``folder/<condition>.json`` stereo diagnostics (``reliocc corrupt dataset``'s format, no tallies) and
    ``train+calib.json``; the corruptions in ``lost`` leave almost no stereo, the others most of it."""
    written = {}
    for name in ("train+calib", *conditions):
        corruption = parse_condition(name)[0] if name != "train+calib" else "clean"
        keep = 0.05 if corruption in lost else (1.0 if name in ("clean", "train+calib") else rng.uniform(0.9, 0.97))
        total = {"coverage": 0.7 * keep, "median_relative_error": 0.05 / keep, "pixels": 1000,
                 "within_5pct": 0.35 * keep}
        doc = {"condition": name, "reference": "rendered depth", "frames": 3, "max_range_m": 51.2,
               "total": total, "sequences": {"08": {"frames": 3, **total}}}
        write_json(folder / f"{name}.json", doc)
        written[name] = doc
    return written


def write_specimen_samples(
    path: Path, rng: np.random.Generator, *, count: int = 2, shape: tuple[int, int, int] = (32, 32, 4),
    with_sigma: bool = False, sequences: Sequence[str] | None = None,
) -> dict[str, np.ndarray]:
    """A samples npz: a ground plane with a few boxes, predictions wrong on 10 %, confidences, optional sigma;
    every sample of sequence ``08`` unless ``sequences`` (one per sample) says otherwise."""
    labels = np.zeros((count, *shape), dtype=np.uint8)
    labels[..., 0] = 9  # road
    for s in range(count):
        for _ in range(4):
            x, y = rng.integers(0, shape[0] - 4), rng.integers(0, shape[1] - 4)
            labels[s, x:x + 4, y:y + 4, 1:3] = rng.choice([1, 13, 15])
        labels[s, :, : shape[1] // 8, :] = IGNORE
    wrong = rng.uniform(size=labels.shape) < 0.1
    pred = np.where(wrong, rng.integers(0, len(CLASS_NAMES), labels.shape), labels).astype(np.uint8)
    pred[labels == IGNORE] = 0
    confidence = np.where(wrong, rng.uniform(0.3, 0.8, labels.shape), rng.uniform(0.6, 1.0, labels.shape))
    arrays = {
        "labels": labels, "pred": pred, "confidence": confidence.astype(np.float16),
        "sequence": np.array(list(sequences) if sequences is not None else ["08"] * count),
        "frame": np.arange(count, dtype=np.int64) * 5,
    }
    if with_sigma:
        arrays["sigma"] = (1.0 - confidence + rng.uniform(0, 0.2, labels.shape)).astype(np.float16)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **arrays)
    return arrays


# -------------------------------------------------------------------------------- per-scan states
STATE_GRID = (8, 8, 4)
STATE_ECE_BINS = 15
STATE_FINE_BINS = 200
STATE_PRR_BINS = 100
"""Specimen states: SemanticKITTI's 20 classes, the metrics' 15 ECE bins, PRR tallied in 200 fine bins (the
metrics files' PRR) and coarsened to 100 (the states'), as ``evaluate.states`` does at 10000 -> 1000."""


def specimen_scan_tally(rng: np.random.Generator, skill: float, *, sigma: bool = False, scan: int = 0,
                        grid: tuple[int, int, int] = STATE_GRID, fine_bins: int = STATE_FINE_BINS) -> dict[str, np.ndarray]:
    """One scan's ``results.as_arrays(Tallies.tensors())`` from ``tally_batch`` on a made-up scan: labels mostly
    empty, 5 % ignored, the same for every model (drawn from ``scan``, as the val labels are); the prediction
    right with probability ``skill`` (drawn from ``rng``), confident where right more often."""
    import torch

    from reliocc.metrics import results
    from reliocc.metrics.statistics import Tallies, tally_batch

    classes, voxels = len(CLASS_NAMES), int(np.prod(grid))
    truth = np.random.default_rng([20240601, scan])
    labels = truth.choice(classes, size=voxels, p=np.r_[0.6, np.full(classes - 1, 0.4 / (classes - 1))])
    ignored = truth.random(voxels) < 0.05
    right = rng.random(voxels) < skill
    pred = np.where(right, labels, rng.integers(0, classes, voxels))
    logits = rng.normal(size=(voxels, classes))
    logits[np.arange(voxels), pred] += np.where(right, 3.0, 1.0) + rng.gamma(2.0, 1.0, voxels)
    probs = np.exp(logits - logits.max(1, keepdims=True))
    probs /= probs.sum(1, keepdims=True)
    labels[ignored] = IGNORE
    p = torch.from_numpy(np.ascontiguousarray(probs.T, dtype=np.float32)).reshape(1, classes, *grid)
    y = torch.from_numpy(labels.astype(np.uint8)).reshape(1, *grid)
    s = torch.from_numpy((1.0 - probs.max(1) + 0.05 * rng.random(voxels)).astype(np.float32)).reshape(1, *grid)
    out = Tallies.zeros(classes, STATE_ECE_BINS, fine_bins)
    distance = torch.linspace(0.0, 50.0, voxels).reshape(grid)  # the evaluation gives every voxel its range
    tally_batch(p, y, s if sigma else None, out, tolerance=1e-3, voxel_range=distance)
    return results.as_arrays(out.tensors())


def specimen_scans(streets: int = 2, per_street: int = 3) -> tuple[list[str], list[str]]:
    """Scan ids ``SS/FFFFFF`` and their streets ``SS``."""
    scans = [f"{s:02d}/{f * 5:06d}" for s in range(streets) for f in range(per_street)]
    return scans, [scan.split("/")[0] for scan in scans]


def specimen_run(rng: np.random.Generator, skills: Sequence[float], scans: Sequence[str], streets: Sequence[str], *,
                 sigma: bool = False, fine_bins: int = STATE_FINE_BINS, prr_bins: int = STATE_PRR_BINS,
                 grid: tuple[int, int, int] = STATE_GRID):
    """(metrics dict as ``OccupancyMetrics.compute()`` gives it, states) of one (model, condition) whose scan i
    has skill ``skills[i]``: the metrics from the summed fine tallies, the states coarsened."""
    from reliocc.metrics import results
    from reliocc.metrics.scan_states import ScanStates

    tallies = [specimen_scan_tally(rng, skill, sigma=sigma, scan=i, fine_bins=fine_bins, grid=grid)
               for i, skill in enumerate(skills)]
    states = ScanStates.from_tallies(tallies, scans, streets, prr_bins=prr_bins)
    fine = ScanStates.from_tallies(tallies, scans, streets)
    metrics = results.summarise(fine.summed(), class_names=CLASS_NAMES, ece_bins=STATE_ECE_BINS,
                                prr_bins=fine_bins, curve_points=11)
    return metrics, states


def write_specimen_run_with_states(
    metrics_dir: Path, states_dir: Path, model: str, condition: str, metrics: dict, states, seed: int | None = None
) -> tuple[Path, Path]:
    """``<metrics>/<condition>/[seed<k>/]<model>.json`` and the states beside, in ``states_dir``."""
    from reliocc.metrics.scan_states import write_states

    folder = condition if seed is None else f"{condition}/seed{seed}"
    doc = {"model": model, "condition": condition, "metrics": metrics,
           "run": {"checkpoint_sha256": "0" * 64, "num_samples": states.num_scans, "device": "cpu", "mc_samples": 1,
                   "calibrator": None}}
    json_path, states_path = metrics_dir / folder / f"{model}.json", states_dir / folder / f"{model}.npz"
    write_json(json_path, doc)
    states_path.parent.mkdir(parents=True, exist_ok=True)
    write_states(states_path, states)
    return json_path, states_path


def write_specimen_tree_with_states(
    metrics_dir: Path, states_dir: Path, skills: dict[str, float], conditions: Sequence[str], rng: np.random.Generator,
    *, seeds: Sequence[int] | None = None, references: Sequence[str] = (), streets: int = 2, per_street: int = 3,
    sigma: Sequence[str] = (),
) -> dict[tuple[str, str, int | None], dict]:
    """Metrics files and states of every model of ``skills`` (its skill on clean; a corruption lowers it) under
    every condition, per seed of ``seeds`` (None: the flat layout), and of ``references`` on clean without seed.
    Scan skill varies around the model's skill. Returns (model, condition, seed) -> metrics written."""
    scans, street_ids = specimen_scans(streets, per_street)
    written = {}
    for model, skill in skills.items():
        for condition in conditions:
            for seed in (seeds if seeds is not None else [None]):
                level = skill * (_strength(condition) if condition != CLEAN else 1.0)
                scan_skills = np.clip(level + rng.normal(0.0, 0.05, len(scans)), 0.05, 0.98)
                metrics, states = specimen_run(rng, scan_skills, scans, street_ids, sigma=model in sigma)
                write_specimen_run_with_states(metrics_dir, states_dir, model, condition, metrics, states, seed)
                written[(model, condition, seed)] = metrics
    for reference in references:
        metrics, states = specimen_run(rng, np.full(len(scans), 0.3), scans, street_ids)
        write_specimen_run_with_states(metrics_dir, states_dir, reference, CLEAN, metrics, states)
        written[(reference, CLEAN, None)] = metrics
    return written
