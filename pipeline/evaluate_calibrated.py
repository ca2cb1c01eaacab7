"""``reliocc evaluate calibrated``: every offline calibrator of ``evaluate.calibrators`` under one condition.

    reliocc evaluate calibrated --checkpoint models/baseline.pt --calibrators-dir models/offline \\
        --data data/dataset [--images data/corrupted/fog-strong] --condition fog-strong \\
        --out-dir reports/metrics/offline/fog-strong [--samples-dir artifacts/samples/offline/fog-strong]

The frozen network (``evaluate.calibration_base``) runs once per batch; each calibrator's
probabilities stream into its own metrics, written as ``OUT_DIR/<method>.json`` (and
``SAMPLES_DIR/<method>.npz``). Both folders are replaced whole and atomically.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from pipeline.display import print_metrics_table
from pipeline.options import DataDir, ParamsPath, SetOverrides, load, record_timing, reports_errors, resolve_device
from pipeline.params import ParamsError
from pipeline.params.data import DataParams
from pipeline.params.evaluation import EvaluateParams
from pipeline.params.models import ModelsParams

app = typer.Typer()


@app.command("calibrated")
@reports_errors
def calibrated_command(
    checkpoint: Annotated[Path, typer.Option("--checkpoint", help="The frozen network's checkpoint.")],
    out_dir: Annotated[Path, typer.Option("--out-dir", help="Folder of <method>.json metrics (replaced whole).")],
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
    calibrators_dir: Annotated[Path, typer.Option("--calibrators-dir", help="Folder of <method>.pt calibrators.")] = Path(
        "models/offline"
    ),
    data: DataDir = Path("data/dataset"),
    images: Annotated[Path | None, typer.Option("--images", help="Corrupted copy of the val images (default: clean).")] = None,
    condition: Annotated[str, typer.Option("--condition", help="Condition name recorded in the JSON.")] = "clean",
    samples_dir: Annotated[Path | None, typer.Option("--samples-dir", help="Folder of <method>.npz samples.")] = None,
) -> None:
    """Evaluate every calibrator of evaluate.calibrators on the frozen network under one condition."""
    import torch

    from reliocc.atomic import atomic_dir, write_json
    from reliocc.data.dataset import open_split
    from reliocc.engine.evaluation import EvaluationSettings, evaluate_checkpoint
    from reliocc.engine.infer import save_samples_npz

    p = load(params, sets, seed=int, device=str, data=DataParams, models=ModelsParams, evaluate=EvaluateParams)
    e = p.evaluate
    if not e.calibrators:
        raise ParamsError("evaluate.calibrators is empty: nothing to evaluate")
    torch.set_num_threads(e.threads)
    dataset, fingerprint = open_split(data, "val", window=p.data.window, image_size=p.data.image_size,
                                      grid_downsample=p.data.grid_downsample, image_root=images)
    settings = EvaluationSettings(batch_size=e.batch_size, workers=e.workers, ece_bins=e.metrics.ece_bins,
                                  prr_bins=e.metrics.prr_bins, save_samples=e.save_samples, seed=p.seed)
    start = time.perf_counter()
    result = evaluate_checkpoint(
        checkpoint, dataset, name=e.calibration_base, architecture=p.models.architecture,
        method=p.models.online[e.calibration_base], fingerprint=fingerprint, condition=condition, settings=settings,
        device=resolve_device(p.device), calibrators={n: calibrators_dir / f"{n}.pt" for n in e.calibrators},
        with_samples=samples_dir is not None, images=images,
    )
    wall = time.perf_counter() - start
    documents = {n: d for n, d in result.documents.items() if n != e.calibration_base}  # the raw network is evaluate@'s
    with atomic_dir(out_dir) as tmp:
        for name, document in documents.items():
            write_json(tmp / f"{name}.json", document)
    if samples_dir is not None:
        with atomic_dir(samples_dir) as tmp:
            for name in documents:
                save_samples_npz(tmp / f"{name}.npz", result.samples[name])
    record_timing("evaluate_calibrated", condition, wall, scans=result.num_samples)
    print_metrics_table({name: d["metrics"] for name, d in documents.items()}, f"condition: {condition}")
    typer.echo(f"{len(documents)} calibrators in {wall:.1f} s -> {out_dir}")
