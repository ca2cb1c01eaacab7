"""``reliocc evaluate condition``: every model of ``evaluate`` under one condition (the ``evaluate@`` stage).

    reliocc evaluate condition --condition fog-strong [--recompute]

For every training seed S of ``train.seeds``: writes the metrics of every online model of
``evaluate.models`` (and of the models of ``train.extra_seeds`` for its seeds), every calibrator of ``evaluate.calibrators`` (on the frozen
``evaluate.calibration_base``, one forward pass for all) and, under ``clean``, every reference of
``evaluate.references`` (no seed) and every LiDAR model of ``evaluate.lidar`` (it reads the scan, so clean
only; ``.../seed<S>/<model>.json`` like a camera model), with their samples and per-scan states (``evaluate.states``, for
the report's bootstrap intervals), where ``reliocc.layout`` puts them
(``reports/metrics/<K>/seed<S>/<head>.json``, ...); under ``clean`` also every calibrator's fits on the
``calibrate.resamples`` bootstrap resamples of the calib streets (heads ``<name>@r<k>``, metrics only, in
``.../seed<S>/resamples/``; files of other resamples there are removed). The condition's frames and stereo depth
(``data/conditions/<K>``) are decoded once for all. A result whose fingerprint (checkpoint, inputs,
settings, the code evaluation reaches) matches its existing file is kept as it is (``--recompute``
evaluates everything again): when one model changes, the others are not evaluated again.

    reliocc evaluate condition --condition fog-strong --variant clean-stereo

An attribution variant (the ``attribution@<K>`` stage): the models of ``report.attribution.models``, every
training seed of theirs, on K's corrupted images with the clean stereo depth (``clean-stereo``) or on the
clean images with K's stereo depth (``clean-images``), written as condition ``<K>@<variant>``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from pipeline.display import print_metrics_table
from pipeline.options import ParamsPath, SetOverrides, load, record_timing, reports_errors, resolve_device
from pipeline.params import ParamsError
from pipeline.params.calibration import CalibrateParams
from pipeline.params.data import DataParams
from pipeline.params.evaluation import EvaluateParams, ReportParams
from pipeline.params.models import NetworkParams
from reliocc.engine.settings import TrainSettings

app = typer.Typer()


@app.command("condition")
@reports_errors
def condition_command(
    condition: Annotated[str, typer.Option("--condition", help="Condition name, e.g. clean or fog-strong.")],
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
    recompute: Annotated[bool, typer.Option("--recompute", help="Evaluate every model, even those whose result is current.")] = False,
    variant: Annotated[str | None, typer.Option(
        "--variant", help="Attribution variant: clean-stereo (the condition's images, the clean stereo depth) or "
                          "clean-images (the clean images, its stereo depth); report.attribution.models only.")] = None,
) -> None:
    """Evaluate every model, calibrator and (clean) reference of the params under one condition (or the attribution
    models under one of its variants)."""
    import torch

    from corruptions.naming import CLEAN
    from reliocc.data.dataset import open_split
    from reliocc.engine.condition import HeadFolders, Network, evaluate_condition, remove_other_heads, tree_digest
    from reliocc.engine.train import CachedSamples
    from reliocc.layout import (ATTRIBUTION_VARIANTS, CLEAN_IMAGES, CLEAN_STEREO, Layout, parse_resample_head, resample_head,
                                variant_name)

    p = load(params, sets, device=str, data=DataParams, models=NetworkParams, train=TrainSettings, evaluate=EvaluateParams,
             calibrate=CalibrateParams)
    e, layout = p.evaluate, Layout()
    if condition not in e.conditions:
        raise ParamsError(f"--condition {condition!r} is not in evaluate.conditions ({', '.join(e.conditions)})")
    models, name = e.models, condition
    if variant is not None:
        if variant not in ATTRIBUTION_VARIANTS:
            raise ParamsError(f"--variant {variant!r}: expected one of {', '.join(ATTRIBUTION_VARIANTS)}")
        attribution = load(params, sets, report=ReportParams).report.attribution  # read only for a variant
        if condition not in attribution.conditions:
            raise ParamsError(f"--condition {condition!r} is not in report.attribution.conditions "
                              f"({', '.join(attribution.conditions) or 'none'})")
        models, name = attribution.models, variant_name(condition, variant)
    torch.set_num_threads(e.threads)
    images = layout.condition(CLEAN if variant == CLEAN_IMAGES else condition)
    stereo = layout.condition(CLEAN if variant == CLEAN_STEREO else condition)
    lidar = e.lidar if condition == CLEAN else []  # the scan is not a camera: corruptions do not reach it
    for lidar_model in lidar:
        if p.models.method(lidar_model).sensor != "lidar":
            raise ParamsError(f"evaluate.lidar: {lidar_model!r} does not read the LiDAR scan "
                              f"(models.online.{lidar_model}.method)")
    dataset, fingerprint = open_split(layout.dataset, "val", **p.data.sample_args(), image_root=images, stereo_root=stereo,
                                      with_scan=bool(lidar))
    cached = CachedSamples(dataset)
    digest = tree_digest(images) if images == stereo else f"images {tree_digest(images)} stereo {tree_digest(stereo)}"
    shared = {"condition": name, "fingerprint": fingerprint, "inputs_digest": digest,
              "device": resolve_device(p.device), "reuse": not recompute}
    references = e.references if condition == CLEAN else []
    seeds = sorted({s for m in models for s in p.train.seeds_of(m)} | (set(p.train.seeds) if lidar else set()))
    online = {seed: [m for m in models if seed in p.train.seeds_of(m)] for seed in seeds}
    offline = {seed: e.calibrators if seed in p.train.seeds and variant is None else [] for seed in seeds}
    scans = {seed: lidar if seed in p.train.seeds else [] for seed in seeds}
    resamples = range(p.calibrate.resamples if condition == CLEAN else 0)

    def resampled(seed: int) -> dict[str, Path]:
        return {resample_head(c, k): layout.resampled_calibrator(c, seed, k) for c in offline[seed] for k in resamples}

    wanted = [(layout.checkpoint(r, None), layout.checkpoint_stage(r, None)) for r in references]
    for seed in seeds:
        extra = seed not in p.train.seeds
        wanted += [(layout.checkpoint(m, seed), layout.checkpoint_stage(m, seed, extra)) for m in online[seed]]
        wanted += [(layout.checkpoint(m, seed), layout.lidar_stage(m, seed)) for m in scans[seed]]
        wanted += [(layout.calibrator(c, seed), layout.calibrator_stage(seed)) for c in offline[seed]]
        wanted += [(path, layout.calibrator_stage(seed)) for path in resampled(seed).values()]
    for path, stage in wanted:
        if not path.is_file():
            raise ParamsError(f"{path}: no such checkpoint; run `dvc repro {stage}` first")
    start = time.perf_counter()
    status: dict[str, str] = {}
    documents: dict[str, dict] = {}
    runs = [(seed, [Network(name=m, checkpoint=layout.checkpoint(m, seed), architecture=p.models.architecture,
                            method=p.models.method(m)) for m in online[seed]]
             + [Network(name=m, checkpoint=layout.checkpoint(m, seed), method=p.models.method(m)) for m in scans[seed]],
             {c: layout.calibrator(c, seed) for c in offline[seed]}) for seed in seeds]
    if references:
        runs.append((None, [Network(name=r, checkpoint=layout.checkpoint(r, None), method=p.models.method(r))
                            for r in references], {}))
    samples = variant is None  # the figures draw plain conditions only
    for seed, networks, calibrators in runs:
        extra = resampled(seed) if seed is not None and calibrators else {}
        folders = None if seed is None else HeadFolders(metrics=layout.resample_results("metrics", name, seed))
        result = evaluate_condition(
            cached, networks=networks, calibration_base=e.calibration_base if calibrators else None, calibrators=calibrators,
            settings=e.evaluation_settings(p.train.seeds[0] if seed is None else seed, states=True, samples=samples),
            out_dir=layout.results("metrics", name, seed),
            samples_dir=layout.results("samples", name, seed) if samples else None,
            states_dir=layout.results("states", name, seed), resampled=extra, resampled_folders=folders, **shared,
        )
        if folders is not None:
            remove_other_heads(folders, set(extra))
        prefix = "" if seed is None else f"{layout.results('metrics', name, seed).name}/"
        status.update({prefix + head: s for head, s in result.status.items()})
        documents.update({prefix + head: d["metrics"] for head, d in result.documents.items()})
    wall = time.perf_counter() - start
    record_timing("evaluate", name, wall, evaluated=len(documents), reused=len(status) - len(documents))
    shown = {head: d for head, d in documents.items() if parse_resample_head(head) is None}  # not the resamples' rows
    if shown:
        print_metrics_table(shown, f"condition: {name}")
    typer.echo(f"{name}: {len(documents)} evaluated, {len(status) - len(documents)} re-used (inputs unchanged) "
               f"on {len(dataset)} scans in {wall:.1f} s -> {layout.results('metrics', name)}")
