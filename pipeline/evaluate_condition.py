"""``reliocc evaluate condition``: every model of ``evaluate`` under one condition (the ``evaluate@`` stage).

    reliocc evaluate condition --condition fog-strong --data data/dataset --images data/conditions/fog-strong \\
        --stereo data/conditions/fog-strong --models-dir models --out-dir reports/metrics/fog-strong \\
        [--samples-dir artifacts/samples/fog-strong] [--states-dir artifacts/states/fog-strong] [--recompute]

For every training seed S of ``train.seeds``: writes ``OUT_DIR/seedS/<model>.json`` for every online
model of ``evaluate.models`` (``MODELS_DIR/seedS/<model>.pt``), every calibrator of
``evaluate.calibrators`` (``MODELS_DIR/seedS/offline/``, on the frozen ``evaluate.calibration_base``,
one forward pass for all); under ``clean`` also ``OUT_DIR/<reference>.json`` for every reference of
``evaluate.references`` (``MODELS_DIR/reference/``: they have no seed). ``--samples-dir`` and
``--states-dir`` (every scan's metric states, ``evaluate.states``, for the report's bootstrap
intervals) follow the same layout. The condition's frames are decoded once for all.
A result whose fingerprint (checkpoint, inputs, settings, code) matches its existing file is kept
as it is (``--recompute`` evaluates everything again): when one model changes, the others are not
evaluated again.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import typer

from pipeline.display import print_metrics_table
from pipeline.options import DataDir, ParamsPath, SetOverrides, StereoDir, load, record_timing, reports_errors, resolve_device
from pipeline.params import ParamsError
from pipeline.params.data import DataParams
from pipeline.params.evaluation import EvaluateParams
from pipeline.params.models import NetworkParams
from reliocc.engine.settings import TrainSettings

app = typer.Typer()


@app.command("condition")
@reports_errors
def condition_command(
    condition: Annotated[str, typer.Option("--condition", help="Condition name, e.g. clean or fog-strong.")],
    out_dir: Annotated[Path, typer.Option("--out-dir", help="Folder of <model>.json metrics (kept across runs).")],
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
    data: DataDir = Path("data/dataset"),
    images: Annotated[Path | None, typer.Option("--images", help="The condition's copy of the val images (default: the dataset's).")] = None,
    stereo: StereoDir = None,
    models_dir: Annotated[Path, typer.Option("--models-dir", help="Checkpoints: NAME.pt, offline/NAME.pt.")] = Path("models"),
    samples_dir: Annotated[Path | None, typer.Option("--samples-dir", help="Folder of <model>.npz samples for the figures.")] = None,
    states_dir: Annotated[Path | None, typer.Option("--states-dir", help="Folder of <model>.npz per-scan metric states (bootstrap).")] = None,
    recompute: Annotated[bool, typer.Option("--recompute", help="Evaluate every model, even those whose result is current.")] = False,
) -> None:
    """Evaluate every model, calibrator and (clean) reference of the params under one condition."""
    import torch

    from corruptions.registry import CLEAN
    from reliocc.data.dataset import open_split
    from reliocc.engine.condition import Network, evaluate_condition, tree_digest
    from reliocc.engine.evaluation import EvaluationSettings
    from reliocc.engine.train import CachedSamples
    from reliocc.seeds import seed_folder

    p = load(params, sets, device=str, data=DataParams, models=NetworkParams, train=TrainSettings, evaluate=EvaluateParams)
    e = p.evaluate
    torch.set_num_threads(e.threads)
    dataset, fingerprint = open_split(data, "val", window=p.data.window, image_size=p.data.image_size,
                                      grid_downsample=p.data.grid_downsample, image_root=images, stereo_root=stereo)
    cached = CachedSamples(dataset)
    inputs = [tree_digest(folder) for folder in (images, stereo) if folder is not None]
    shared = {"condition": condition, "fingerprint": fingerprint, "inputs_digest": ":".join(inputs),
              "device": resolve_device(p.device), "reuse": not recompute}

    def settings(seed: int) -> EvaluationSettings:  # the seed also draws MC dropout's test masks
        return EvaluationSettings(batch_size=e.batch_size, workers=e.workers, ece_bins=e.metrics.ece_bins,
                                  prr_bins=e.metrics.prr_bins, save_samples=e.save_samples, seed=seed,
                                  state_prr_bins=e.states.prr_bins if states_dir is not None else 0,
                                  street_frames=e.states.street_frames)

    def below(folder: Path | None, name: str) -> Path | None:
        return None if folder is None else folder / name

    wanted = [(models_dir / "reference" / f"{r}.pt", f"reference@{r}") for r in (e.references if condition == CLEAN else [])]
    for seed in p.train.seeds:
        level = seed_folder(seed)
        wanted += [(models_dir / level / f"{m}.pt", f"train@{m}-{seed}") for m in e.models]
        wanted += [(models_dir / level / "offline" / f"{c}.pt", f"calibrate@{seed}") for c in e.calibrators]
    for path, stage in wanted:
        if not path.is_file():
            raise ParamsError(f"{path}: no such checkpoint; run `dvc repro {stage}` first")
    start = time.perf_counter()
    status: dict[str, str] = {}
    for seed in p.train.seeds:
        level = seed_folder(seed)
        networks = [Network(name=m, checkpoint=models_dir / level / f"{m}.pt", architecture=p.models.architecture,
                            method=p.models.online[m]) for m in e.models]
        done = evaluate_condition(
            cached, networks=networks, calibration_base=e.calibration_base,
            calibrators={c: models_dir / level / "offline" / f"{c}.pt" for c in e.calibrators}, settings=settings(seed),
            out_dir=out_dir / level, samples_dir=below(samples_dir, level), states_dir=below(states_dir, level), **shared,
        )
        status.update({f"{level}/{head}": s for head, s in done.items()})
    if condition == CLEAN and e.references:
        references = [Network(name=r, checkpoint=models_dir / "reference" / f"{r}.pt", method=p.models.method(r))
                      for r in e.references]
        status.update(evaluate_condition(cached, networks=references, calibration_base=None, calibrators={},
                                         settings=settings(p.train.seeds[0]), out_dir=out_dir, samples_dir=samples_dir,
                                         states_dir=states_dir, **shared))
    wall = time.perf_counter() - start
    evaluated = [h for h, s in status.items() if s == "evaluated"]
    record_timing("evaluate", condition, wall, evaluated=len(evaluated), reused=len(status) - len(evaluated))
    if evaluated:
        print_metrics_table({h: json.loads((out_dir / f"{h}.json").read_text())["metrics"] for h in evaluated},
                            f"condition: {condition}")
    typer.echo(f"{condition}: {len(evaluated)} evaluated, {len(status) - len(evaluated)} re-used (inputs unchanged) "
               f"on {len(dataset)} scans in {wall:.1f} s -> {out_dir}")
