"""``reliocc calibrate``: fit offline calibrators on the frozen network's ``calib`` split outputs.

    reliocc calibrate --method temps --checkpoint models/seed0/baseline.pt --data data/dataset --stereo data/stereo \\
        --out models/seed0/offline/temps.pt [--log reports/calibration/seed0/temps.csv] [--params P --set k=v ...]
    reliocc calibrate [--all] --checkpoint models/seed0/baseline.pt --data data/dataset --stereo data/stereo \\
        --out-dir models/seed0/offline [--log-dir reports/calibration/seed0]

The network (``evaluate.calibration_base``) runs once over the calib split (never val); every
method asked for (default: ``evaluate.calibrators``) is fitted on that one pass and written atomically. Each line printed gives the
calib-split NLL and top-1 ECE before and after, and how many voxels changed their argmax. With
``calibrate.resamples`` = R > 0 every method is also fitted on R bootstrap resamples of the calib streets
(the same pass), written beside its file as ``resamples/<name>@r<k>.pt`` (``reliocc.layout.resample_file``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeline.options import DataDir, ParamsPath, StereoDir, SetOverrides, load, record_timing, reports_errors, resolve_device
from pipeline.params import ParamsError
from pipeline.params.data import DataParams
from pipeline.params.evaluation import EvaluateParams
from pipeline.params.calibration import CalibrateParams, ModelsParams
from reliocc.calibration.config import METHOD_SECTIONS
from reliocc.layout import resample_file

app = typer.Typer()


def chosen_methods(methods: list[str] | None, fit_all: bool, listed: list[str]) -> list[str]:
    """The methods to fit: ``--method``s, every method for ``--all`` (registry order), else ``listed``
    (``evaluate.calibrators``); ParamsError on both options, none at all, unknown or repeated names."""
    methods = list(methods or [])
    if fit_all and methods:
        raise ParamsError("give either --all or --method, not both")
    if fit_all:
        return list(METHOD_SECTIONS)
    methods = methods or list(listed)
    if not methods:
        raise ParamsError(f"evaluate.calibrators is empty: give --method NAME (one of {', '.join(METHOD_SECTIONS)}) or --all")
    for name in methods:
        if name not in METHOD_SECTIONS:
            raise ParamsError(f"--method {name!r}: unknown calibration method (expected one of {', '.join(METHOD_SECTIONS)})")
    if len(set(methods)) != len(methods):
        raise ParamsError("--method: a method is given twice")
    return methods


def file_paths(methods: list[str], one: Path | None, folder: Path | None, option: str, suffix: str) -> dict[str, Path]:
    """``--OPTION`` names the file of a single method, ``--OPTION-dir`` a folder of ``NAME{suffix}``."""
    if one is not None:
        if len(methods) != 1:
            raise ParamsError(f"--{option} names one file: use --{option}-dir with several methods")
        if folder is not None:
            raise ParamsError(f"give either --{option} or --{option}-dir, not both")
        return {methods[0]: one}
    return {} if folder is None else {name: folder / f"{name}{suffix}" for name in methods}


def _percent(x: float) -> str:
    return f"{100 * x:.2f}%"


@app.command("calibrate")
@reports_errors
def calibrate(
    checkpoint: Annotated[Path, typer.Option("--checkpoint", help="Frozen network written by `reliocc train`.")],
    method: Annotated[
        list[str] | None, typer.Option("--method", help="Offline method (repeatable): temps, diris, metac, depts, reliocc_cal, ...")
    ] = None,
    fit_all: Annotated[bool, typer.Option("--all", help="Fit every offline method from one frozen pass.")] = False,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
    data: DataDir = Path("data/dataset"),
    stereo: StereoDir = None,
    out: Annotated[Path | None, typer.Option("--out", help="Calibrator file (one method).")] = None,
    out_dir: Annotated[Path | None, typer.Option("--out-dir", help="Folder of NAME.pt files (default models/offline/).")] = None,
    log: Annotated[Path | None, typer.Option("--log", help="Fitting-curve CSV (one method), e.g. reports/train/temps.csv.")] = None,
    log_dir: Annotated[Path | None, typer.Option("--log-dir", help="Folder of NAME.csv fitting curves.")] = None,
) -> None:
    """Fit offline calibrators on the calib split with the network frozen, and save them."""
    import torch

    from reliocc.engine.calibration import CALIB_SPLIT, calibrate_to_files
    from reliocc.data.dataset import open_split

    p = load(params, sets, device=str, data=DataParams, models=ModelsParams, calibrate=CalibrateParams, evaluate=EvaluateParams)
    names = chosen_methods(method, fit_all, p.evaluate.calibrators)
    paths = file_paths(names, out, out_dir, "out", ".pt") or {n: Path("models/offline") / f"{n}.pt" for n in names}
    logs = file_paths(names, log, log_dir, "log", ".csv")
    resampled = {k: {n: resample_file(paths[n].parent, n, k, ".pt") for n in names} for k in range(p.calibrate.resamples)}
    base = p.evaluate.calibration_base
    torch.set_num_threads(p.calibrate.threads)
    dataset, fingerprint = open_split(data, CALIB_SPLIT, **p.data.sample_args(), stereo_root=stereo)
    result = calibrate_to_files(
        checkpoint, dataset, base_name=base, architecture=p.models.architecture, method=p.models.online[base],
        fingerprint=fingerprint, methods=paths, configs=p.models.offline, fit=p.calibrate.fit,
        ece_bins=p.evaluate.metrics.ece_bins, scans_per_batch=p.calibrate.scans_per_batch, workers=p.calibrate.workers,
        fit_threads=p.calibrate.fit_threads, device=resolve_device(p.device), logs=logs, resampled=resampled,
        street_frames=p.calibrate.resample_street_frames,
    )
    before = result.before
    typer.echo(f"frozen {base} on {result.num_scans} {CALIB_SPLIT} scans: {result.num_voxels} valid voxels in "
               f"{result.frozen_pass_s:.1f} s; NLL {before['nll']:.4f}, ECE {_percent(before['ece'])}")
    for name, fitted in result.methods.items():
        after = fitted.meta["after"]
        info = ", ".join(f"{k} {v:.4g}" for k, v in fitted.meta["fit"]["info"].items())
        record_timing("calibrate", name, fitted.fit_wall_time_s + result.frozen_pass_s, frozen_pass_s=result.frozen_pass_s)
        typer.echo(f"{name}: {fitted.meta['fit']['steps']} steps in {fitted.fit_wall_time_s:.1f} s ({info}); NLL "
                   f"{before['nll']:.4f} -> {after['nll']:.4f}, ECE {_percent(before['ece'])} -> {_percent(after['ece'])}, "
                   f"argmax changed {_percent(after['argmax_changed'])} -> {paths[name]}")
    for k, fitted in result.resamples.items():
        wall = sum(f.fit_wall_time_s for f in fitted.values())
        record_timing("calibrate", f"resample{k}", wall)
        ece = ", ".join(f"{n} {_percent(f.meta['after']['ece'])}" for n, f in fitted.items())
        first = next(iter(fitted.values()))
        typer.echo(f"resample {k}: streets {' '.join(result.resample_streets[k])} ({first.meta['num_voxels']} voxels): "
                   f"{len(fitted)} fits in {wall:.1f} s; ECE after {ece} -> {resampled[k][next(iter(fitted))].parent}")
