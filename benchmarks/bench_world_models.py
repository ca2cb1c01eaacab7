"""Does seeing pay on the world? Trained checkpoints against the prior on clean val, with paired intervals.

    python benchmarks/bench_world_models.py --prior models/reference/prior.pt \\
        --model baseline=models/seed0/baseline.pt [--model NAME=PATH --set models.architecture.location_prior=false ...] \\
        [--data data/dataset] [--stereo data/conditions/clean] [--json OUT]

Each model is evaluated by the project's evaluation (``reliocc.engine.evaluation.evaluate_checkpoint``,
the same as ``reliocc evaluate model``) with per-scan states; the intervals are the report's
two-stage bootstrap (whole val streets, then scans within them; ``report.bootstrap``). Printed per
model: completion IoU and precision, mIoU, the paired IoU difference to the prior and its 95 %
interval, the mIoU ratio to the prior, and the classes holding >= 1 % of the occupied voxels where
its IoU is below the prior's.

``--set`` applies to the next ``--model`` only (an architecture switch such as
``models.architecture.location_prior=false`` that the checkpoint was trained with).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.params import load_params  # noqa: E402
from pipeline.params.data import DataParams  # noqa: E402
from reliocc.classes import CLASS_NAMES, NUM_CLASSES  # noqa: E402


def _evaluate(name: str, checkpoint: Path, sets: list[str], args, images: Path | None = None) -> tuple[dict, object]:
    from pipeline.params.evaluation import EvaluateParams
    from pipeline.params.models import NetworkParams
    from reliocc.engine.settings import TrainSettings
    from reliocc.data.dataset import open_split
    from reliocc.engine.evaluation import evaluate_checkpoint

    p = load_params(args.params, sets, data=DataParams, models=NetworkParams, evaluate=EvaluateParams, train=TrainSettings)
    model = "prior" if name == "prior" else name.split(":", 1)[0]
    import torch

    torch.set_num_threads(p.evaluate.threads)
    dataset, fingerprint = open_split(args.data, "val", **p.data.sample_args(),
                                      stereo_root=args.stereo if images is None else images, image_root=images)
    method = p.models.method(model)
    result = evaluate_checkpoint(checkpoint, dataset, name=model, architecture=None if method.reference else
                                 p.models.architecture, method=method, fingerprint=fingerprint,
                                 condition="clean" if images is None else images.name,
                                 settings=p.evaluate.evaluation_settings(p.train.seeds[0], states=True, samples=False),
                                 device="cpu", calibrators={}, with_samples=False, split="val", images=images)
    return result.documents[model], result.states[model]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", type=Path, default=ROOT / "params.yaml")
    ap.add_argument("--data", type=Path, default=ROOT / "data/dataset")
    ap.add_argument("--stereo", type=Path, default=ROOT / "data/conditions/clean")
    ap.add_argument("--prior", type=Path, required=True)
    ap.add_argument("--model", action="append", default=[], help="NAME=CHECKPOINT (NAME: a models.online key, "
                    "optionally NAME:label)")
    ap.add_argument("--set", action="append", default=[], dest="sets", help="override for the next --model")
    ap.add_argument("--condition", type=Path, action="append", default=[],
                    help="a condition's tree (data/conditions/NAME): each model is evaluated there too, with the paired "
                         "ratio of its mIoU to its clean mIoU")
    ap.add_argument("--json", type=Path, default=None)
    args, _ = ap.parse_known_args()
    # pair every --set with the --model that follows it
    raw = sys.argv[1:]
    plans, pending = [], []
    for k, token in enumerate(raw):
        if token == "--set":
            pending.append(raw[k + 1])
        elif token == "--model":
            name, path = raw[k + 1].split("=", 1)
            plans.append((name, Path(path), pending))
            pending = []
    from reliocc.metrics.bootstrap import bootstrap_counts, paired_difference, paired_ratio

    prior_doc, prior_states = _evaluate("prior", args.prior, [], args)
    counts = bootstrap_counts(prior_states.scans, prior_states.streets, 1000, 0, stream=("bootstrap", "world"))
    support = np.asarray([prior_doc["metrics"]["class_voxels"][c] for c in CLASS_NAMES])
    occupied = support[1:].sum()
    big = [c for c in range(1, NUM_CLASSES) if support[c] >= 0.01 * occupied]
    out = {"prior": {"iou": prior_doc["metrics"]["iou"], "precision": prior_doc["metrics"]["precision"],
                     "miou": prior_doc["metrics"]["miou"]}, "models": {}}
    print(f"val: {len(set(prior_states.streets))} streets, {len(prior_states.scans)} scans")
    print(f"prior: IoU {100 * prior_doc['metrics']['iou']:.2f}  precision {100 * prior_doc['metrics']['precision']:.2f}  "
          f"mIoU {100 * prior_doc['metrics']['miou']:.2f}")
    for name, checkpoint, sets in plans:
        doc, states = _evaluate(name, checkpoint, sets, args)
        m = doc["metrics"]
        diff = paired_difference(states, prior_states, counts, "iou")
        ratio = paired_ratio(states, prior_states, counts, "miou")
        worse = [CLASS_NAMES[c] for c in big if m["per_class_iou"][CLASS_NAMES[c]] < prior_doc["metrics"]["per_class_iou"][CLASS_NAMES[c]]]
        out["models"][name] = {"sets": sets, "iou": m["iou"], "precision": m["precision"], "miou": m["miou"],
                               "iou_minus_prior": {"point": diff.point, "low": diff.low, "high": diff.high},
                               "miou_over_prior": {"point": ratio.point, "low": ratio.low, "high": ratio.high},
                               "classes_below_prior": worse, "class_iou": m["per_class_iou"]}
        print(f"{name} {' '.join(sets)}: IoU {100 * m['iou']:.2f}  precision {100 * m['precision']:.2f}  "
              f"mIoU {100 * m['miou']:.2f}; IoU - prior {100 * diff.point:+.2f} pp [{100 * diff.low:+.2f}, "
              f"{100 * diff.high:+.2f}]; mIoU / prior {ratio.point:.2f} [{ratio.low:.2f}, {ratio.high:.2f}]; "
              f"classes >= 1 % below the prior: {worse or 'none'}")
        for tree in args.condition:
            cdoc, cstates = _evaluate(name, checkpoint, sets, args, images=tree)
            keep = paired_ratio(cstates, states, counts, "miou")
            out["models"][name][tree.name] = {"iou": cdoc["metrics"]["iou"], "miou": cdoc["metrics"]["miou"],
                                              "miou_over_clean": {"point": keep.point, "low": keep.low, "high": keep.high}}
            print(f"  {tree.name}: IoU {100 * cdoc['metrics']['iou']:.2f}  mIoU {100 * cdoc['metrics']['miou']:.2f}; "
                  f"mIoU / clean {keep.point:.3f} [{keep.low:.3f}, {keep.high:.3f}]")
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
