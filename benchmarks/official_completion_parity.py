"""Our ``.label`` evaluation against the official ``evaluate_completion.py``, number for number.

Runs PRBonn/semantic-kitti-api's ``evaluate_completion.py`` (a checkout you provide; nothing of it is
copied into this repository) and ``reliocc evaluate predictions`` on the same predictions, then compares
every number of the official ``scores.txt`` (``iou_completion``, ``iou_mean``, 19 ``iou_<class>``) with
our JSON's ``semantickitti`` block and with our ``metrics.iou`` / ``metrics.miou``, as float64 bits.

Two trees:
  * ``--data DATASET``: a reliocc dataset folder (e.g. the tiny synthetic world) and ``--predictions DIR``
    (e.g. the foreign model's output); without ``--predictions``, a degraded copy of the ground truth.
  * ``--real-frames N``: a real-size (256 x 256 x 32) SemanticKITTI tree of N frames in a temporary
    folder, every raw id of learning_map in its ground truth, 10 % .invalid, with predictions that hold
    every predictable raw id (raw 255 = moving-motorcyclist and 252 = moving-car included).

The official script is run from a temporary copy with two edits, both for today's Python stack and
neither touching the arithmetic: ``np.bool`` -> ``bool`` (removed in NumPy 1.24) and the unused
``import scipy.io`` dropped (scipy is not a dependency here). Its config's ``split.valid`` is set to
the evaluated sequences.

    git clone https://github.com/PRBonn/semantic-kitti-api /tmp/semantic-kitti-api
    .venv/bin/python benchmarks/official_completion_parity.py --api /tmp/semantic-kitti-api \
        --data data/dataset --predictions predictions/foreign/clean --real-frames 2

``--api`` may also be a bare git directory (its HEAD is read with ``git show``). Exit status 1 when
any number differs.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from reliocc.classes import LEARNING_MAP  # noqa: E402
from reliocc.data.grid import VoxelGrid  # noqa: E402
from reliocc.data.manifest import grid_from_manifest, resolve_tree, splits_for  # noqa: E402
from reliocc.data.semantickitti import list_labelled_frames, read_raw_labels, sequence_dir, write_voxels  # noqa: E402
from reliocc.metrics.label_predictions import PREDICTABLE_RAW_IDS  # noqa: E402

API_FILES = ("evaluate_completion.py", "auxiliary/np_ioueval.py", "config/semantic-kitti.yaml")


def official_copy(api: Path, into: Path) -> Path:
    """A runnable copy of the official evaluator in ``into`` (the two compatibility edits applied)."""
    for rel in API_FILES:
        target = into / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        if (api / rel).is_file():
            shutil.copyfile(api / rel, target)
        else:  # a bare git directory (e.g. a mirror)
            target.write_bytes(subprocess.run(["git", "--git-dir", str(api), "show", f"HEAD:{rel}"],
                                              check=True, capture_output=True).stdout)
    (into / "auxiliary" / "__init__.py").touch()
    script = into / "evaluate_completion.py"
    text = script.read_text()
    for old, new in (("dtype=np.bool)", "dtype=bool)"), ("import scipy.io as sio\n", "")):
        if old not in text:
            raise SystemExit(f"{script}: expected {old!r} in the official script; is this PRBonn/semantic-kitti-api?")
        text = text.replace(old, new)
    script.write_text(text)
    return into


def run_official(evaluator: Path, dataset: Path, predictions: Path, sequences: list[str], out: Path) -> dict:
    config = yaml.safe_load((evaluator / "config" / "semantic-kitti.yaml").read_text())
    config["split"]["valid"] = [int(s) for s in sequences]
    cfg = out / "semantic-kitti.yaml"
    cfg.write_text(yaml.safe_dump(config))
    subprocess.run([sys.executable, "evaluate_completion.py", "--dataset", str(dataset), "--predictions",
                    str(predictions), "--datacfg", str(cfg), "--split", "valid", "--output", str(out)],
                   cwd=evaluator, check=True, capture_output=True, text=True)
    return yaml.safe_load((out / "scores.txt").read_text())


def run_ours(predictions: Path, data: Path, out: Path, extra: list[str]) -> dict:
    subprocess.run([sys.executable, "-m", "pipeline", "evaluate", "predictions", str(predictions), "--data", str(data),
                    "--out", str(out), "--params", str(ROOT / "configs" / "tiny.yaml"), *extra],
                   cwd=ROOT, check=True, capture_output=True, text=True)
    return json.loads(out.read_text())


def degraded_predictions(root: Path, sequences: list[str], shape: tuple[int, int, int], out: Path, seed: int) -> None:
    """The ground truth with 30 % of its voxels replaced by random predictable raw ids."""
    rng = np.random.default_rng(seed)
    ids = np.array(PREDICTABLE_RAW_IDS, dtype=np.uint16)
    grid = VoxelGrid(shape=shape)
    for seq in sequences:
        folder = out / "sequences" / seq / "predictions"
        folder.mkdir(parents=True, exist_ok=True)
        for frame in list_labelled_frames(root, seq):
            raw = read_raw_labels(sequence_dir(root, seq) / "voxels" / f"{frame:06d}.label", grid).copy()
            raw[~np.isin(raw, ids)] = 0
            swap = rng.random(shape) < 0.3
            raw[swap] = rng.choice(ids, size=int(swap.sum()))
            raw.astype("<u2").tofile(folder / f"{frame:06d}.label")


def real_size_tree(folder: Path, frames: int, seed: int) -> tuple[Path, Path]:
    """(dataset root, predictions) of a 256 x 256 x 32 tree with ``frames`` frames of sequence 08."""
    rng = np.random.default_rng(seed)
    grid = VoxelGrid()
    gt_ids = np.array(sorted(LEARNING_MAP), dtype=np.uint16)
    weights = np.where(gt_ids == 0, 20.0, 1.0)
    data, preds = folder / "dataset", folder / "predictions"
    for frame in range(0, 5 * frames, 5):
        raw = rng.choice(gt_ids, size=grid.shape, p=weights / weights.sum()).astype(np.uint16)
        write_voxels(data / "sequences" / "08" / "voxels" / f"{frame:06d}", raw, rng.random(grid.shape) < 0.1)
        pred = np.where(rng.random(grid.shape) < 0.5, raw, rng.choice(np.array(PREDICTABLE_RAW_IDS, np.uint16),
                                                                        size=grid.shape)).astype(np.uint16)
        pred[~np.isin(pred, PREDICTABLE_RAW_IDS)] = 0
        (preds / "sequences" / "08" / "predictions").mkdir(parents=True, exist_ok=True)
        pred.astype("<u2").tofile(preds / "sequences" / "08" / "predictions" / f"{frame:06d}.label")
    return data, preds


def compare(name: str, official: dict, ours: dict) -> bool:
    mine = ours["semantickitti"]
    rows = [(key, official[key], mine.get(key)) for key in official]
    rows += [("metrics.iou", official["iou_completion"], ours["metrics"]["iou"]),
             ("metrics.miou", official["iou_mean"], ours["metrics"]["miou"])]
    equal = [a == b for _, a, b in rows]
    print(f"\n{name}: {sum(equal)} of {len(rows)} numbers bit-identical")
    print(f"  {'key':<28} {'official scores.txt':>22} {'reliocc':>22}")
    for (key, a, b), same in zip(rows, equal):
        if key in ("iou_completion", "iou_mean", "metrics.iou", "metrics.miou") or not same:
            print(f"  {key:<28} {a!r:>22} {b!r:>22} {'' if same else 'DIFFERENT'}")
    return all(equal)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--api", type=Path, required=True, help="semantic-kitti-api checkout (or bare git dir)")
    parser.add_argument("--data", type=Path, help="a reliocc dataset folder (manifest.json)")
    parser.add_argument("--predictions", type=Path, help="predictions for --data (default: degraded ground truth)")
    parser.add_argument("--real-frames", type=int, default=2, help="frames of the real-size tree (0: none)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    ok = True
    with tempfile.TemporaryDirectory(prefix="official-parity-") as tmp:
        tmp = Path(tmp)
        evaluator = official_copy(args.api, tmp / "api")
        if args.data is not None:
            root, manifest = resolve_tree(args.data)
            sequences = splits_for(root, manifest, "val")
            predictions = args.predictions
            if predictions is None:
                predictions = tmp / "tiny-predictions"
                degraded_predictions(root, sequences, grid_from_manifest(manifest).shape, predictions, args.seed)
            (tmp / "tiny").mkdir()
            official = run_official(evaluator, root, predictions, sequences, tmp / "tiny")
            ours = run_ours(predictions, args.data, tmp / "tiny" / "ours.json", [])
            ok &= compare(f"{args.data} (grid {'x'.join(map(str, ours['run']['grid']))}, "
                          f"{ours['run']['num_samples']} frames, predictions {predictions})", official, ours)
        if args.real_frames > 0:
            data, predictions = real_size_tree(tmp / "real", args.real_frames, args.seed)
            official = run_official(evaluator, data, predictions, ["08"], tmp / "real")
            ours = run_ours(predictions, data, tmp / "real" / "ours.json", ["--set", 'data.splits.val=["08"]'])
            ok &= compare(f"real-size tree (256x256x32, {args.real_frames} frames)", official, ours)
    print("\nall equal" if ok else "\nMISMATCH")
    raise SystemExit(0 if ok else 1)


if __name__ == "__main__":
    main()
