"""``reliocc calibrate``: fit offline calibrators on the frozen network's ``calib`` split outputs.

    reliocc calibrate --method temps --checkpoint models/baseline.pt --data data/dataset \\
        --out models/temps.pt [--params P --set k=v ...] [--summary reports/calibrate/temps.json]
    reliocc calibrate --method temps --method diris ... | --all --checkpoint models/baseline.pt \\
        --data data/dataset --out-dir models [--log-dir reports/train]

The network runs once over the calib split (never val); every method asked for is fitted on
that one pass and written atomically to ``--out`` (one method) or ``--out-dir/NAME.pt``. Each
line printed gives the calib-split NLL and top-1 ECE before and after, and how many voxels
changed their argmax. A file's ``meta`` records the frozen network's sha256, the data
fingerprint, the settings and these diagnostics (no wall times: the same inputs give the same
bytes); ``--summary`` also writes them, with timings, as JSON. ``--log``/``--log-dir`` write the
fitting curve as ``reports/train``-style CSV (one row per ``calibrate.log_every`` steps; its
``epoch`` column counts passes over the calib voxels, fractional) with a JSON twin.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any

import typer

from pipeline.options import ParamsPath, SetOverrides, load, reports_errors, resolve_device
from pipeline.params import Params, ParamsError

CALIB_SPLIT = "calib"
"""The only split calibrators are fitted on: held out of training, never the val split."""


def chosen_methods(methods: list[str] | None, fit_all: bool) -> list[str]:
    """The methods to fit, in registry order for ``--all`` (ParamsError on none, unknown or repeated)."""
    from reliocc.calibration import CALIBRATORS

    methods = list(methods or [])
    if fit_all and methods:
        raise ParamsError("give either --all or --method, not both")
    if fit_all:
        return list(CALIBRATORS)
    if not methods:
        raise ParamsError(f"--method NAME is required (one of {', '.join(CALIBRATORS)}) or --all")
    for name in methods:
        if name not in CALIBRATORS:
            raise ParamsError(f"--method {name!r}: unknown calibration method (expected one of {', '.join(CALIBRATORS)})")
    if len(set(methods)) != len(methods):
        raise ParamsError("--method: a method is given twice")
    return methods


def output_paths(methods: list[str], out: Path | None, out_dir: Path | None) -> dict[str, Path]:
    """--out for a single method, else ``out_dir/NAME.pt`` (default ``models/``)."""
    if out is not None:
        if len(methods) != 1:
            raise ParamsError("--out names one file: use --out-dir with several methods")
        if out_dir is not None:
            raise ParamsError("give either --out or --out-dir, not both")
        return {methods[0]: out}
    folder = out_dir or Path("models")
    return {name: folder / f"{name}.pt" for name in methods}


def log_paths(methods: list[str], log: Path | None, log_dir: Path | None) -> dict[str, Path]:
    """Fitting-curve CSV per method: --log for a single method, else ``log_dir/NAME.csv``; none by default."""
    if log is not None:
        if len(methods) != 1:
            raise ParamsError("--log names one file: use --log-dir with several methods")
        if log_dir is not None:
            raise ParamsError("give either --log or --log-dir, not both")
        return {methods[0]: log}
    return {} if log_dir is None else {name: log_dir / f"{name}.csv" for name in methods}


def method_config(p: Params, name: str) -> dict[str, Any]:
    """The ``models.offline`` section of method ``name`` (the ReliOcc ablations share ``reliocc_cal``)."""
    from reliocc.calibration import CONFIG_SECTIONS

    return getattr(p.models.offline, CONFIG_SECTIONS[name]).model_dump()


def _percent(x: float) -> str:
    return f"{100 * x:.2f}%"


def register(app: typer.Typer) -> None:
    """Add the ``calibrate`` command to the root app."""

    @app.command("calibrate")
    @reports_errors
    def calibrate(
        checkpoint: Annotated[Path, typer.Option("--checkpoint", help="Frozen network written by `reliocc train`.")],
        method: Annotated[
            list[str] | None, typer.Option("--method", help="Offline method (repeatable): temps, diris, metac, depts, reliocc_cal, ...")
        ] = None,
        fit_all: Annotated[bool, typer.Option("--all", help="Fit every offline method from one frozen pass.")] = False,
        model: Annotated[str, typer.Option("--model", help="Name of the frozen network in models.online.")] = "baseline",
        params: ParamsPath = Path("params.yaml"),
        sets: SetOverrides = None,
        data: Annotated[Path, typer.Option("--data", help="Dataset folder (holds manifest.json).")] = Path("data/dataset"),
        out: Annotated[Path | None, typer.Option("--out", help="Calibrator file (one method).")] = None,
        out_dir: Annotated[Path | None, typer.Option("--out-dir", help="Folder of NAME.pt files (default models/).")] = None,
        summary: Annotated[Path | None, typer.Option("--summary", help="JSON of fit reports and diagnostics.")] = None,
        log: Annotated[Path | None, typer.Option("--log", help="Fitting-curve CSV (one method), e.g. reports/train/temps.csv.")] = None,
        log_dir: Annotated[Path | None, typer.Option("--log-dir", help="Folder of NAME.csv fitting curves.")] = None,
    ) -> None:
        """Fit offline calibrators on the calib split with the network frozen, and save them."""
        import torch
        from torch.utils.data import DataLoader

        from pipeline.train import online_settings, open_split
        from reliocc.atomic import write_json
        from reliocc.calibration import build_calibrator, calibration_scores, method_seed, save_calibrator
        from reliocc.data.dataset import collate_samples
        from reliocc.engine import EpochRecord, collect_voxel_outputs, write_training_log
        from reliocc.errors import CheckpointError
        from reliocc.models import file_sha256, load_checkpoint

        p = load(params, sets)
        names = chosen_methods(method, fit_all)
        paths = output_paths(names, out, out_dir)
        logs = log_paths(names, log, log_dir)
        configs = {name: method_config(p, name) for name in names}
        device = resolve_device(p.device)
        torch.set_num_threads(p.calibrate.threads)

        dataset, grid, fingerprint = open_split(p, data, CALIB_SPLIT)
        net, _ = load_checkpoint(
            checkpoint, name=model, architecture=p.models.architecture.model_dump(),
            method=online_settings(p, model), grid=grid, data_manifest_sha256=fingerprint,
        )
        head = getattr(net, "head", None)
        if not isinstance(head, torch.nn.Module):
            raise CheckpointError(f"{checkpoint}: model {model!r} has no completion head to calibrate")
        base_sha = file_sha256(checkpoint)
        loader = DataLoader(dataset, batch_size=p.calibrate.scans_per_batch, shuffle=False,
                            collate_fn=collate_samples, num_workers=p.calibrate.workers)
        start = time.perf_counter()
        outputs = collect_voxel_outputs(net, loader, device)
        pass_s = time.perf_counter() - start
        if device != "cpu":
            outputs = type(outputs)(**{k: getattr(outputs, k).to(device) for k in ("logits", "features", "labels", "depth")})
        head = head.to(device)
        torch.set_num_threads(p.calibrate.fit_threads)
        before = calibration_scores(outputs, None, bins=p.evaluate.metrics.ece_bins)
        typer.echo(
            f"frozen {model} ({base_sha[:12]}) on {len(dataset)} {CALIB_SPLIT} scans: {len(outputs)} valid voxels "
            f"in {pass_s:.1f} s; NLL {before['nll']:.4f}, ECE {_percent(before['ece'])}"
        )
        settings = p.calibrate
        record: dict[str, Any] = {"base_model": model, "base_checkpoint_sha256": base_sha, "num_voxels": len(outputs),
                                  "num_scans": len(dataset), "frozen_pass_s": pass_s, "before": before, "methods": {}}
        for name in names:
            calibrator = build_calibrator(name, configs[name], int(outputs.logits.shape[1]), int(outputs.features.shape[1]))
            seed = method_seed(settings.seed, name)
            report = calibrator.fit(
                outputs, head=head, epochs=settings.steps, max_steps=settings.steps, lr=settings.lr,
                batch_size=settings.batch_size, weight_decay=settings.weight_decay,
                generator=torch.Generator().manual_seed(seed), log_every=settings.log_every,
            )
            after = calibration_scores(outputs, calibrator, bins=p.evaluate.metrics.ece_bins)
            fit = report.to_dict()
            wall = fit.pop("wall_time_s")
            curve = fit.pop("curve")  # holds wall times: kept out of the (byte-reproducible) file
            meta = {
                "method": name, "config": configs[name], "preserves_argmax": calibrator.preserves_argmax,
                "base_model": model, "base_checkpoint_sha256": base_sha, "data_manifest_sha256": fingerprint,
                "split": CALIB_SPLIT, "num_scans": len(dataset), "num_voxels": len(outputs),
                "calibrate": settings.model_dump(), "seed": seed,
                "fit": fit, "before": before, "after": after, "torch_version": str(torch.__version__),
            }
            save_calibrator(paths[name], calibrator, meta)
            record["methods"][name] = {**meta, "fit_wall_time_s": wall, "path": str(paths[name]), "curve": curve}
            if name in logs:
                terms = [k for k in curve[0] if k not in ("step", "epoch", "wall_time_s", "total")] if curve else []
                records = [EpochRecord(epoch=row["epoch"], loss=row["total"], terms={k: row[k] for k in terms},
                                       lr=settings.lr, wall_time_s=row["wall_time_s"]) for row in curve]
                write_training_log(logs[name], records, terms, meta={**meta, "fit_wall_time_s": wall,
                                                                     "epoch_column": "passes over the calib voxels so far"})
            info = ", ".join(f"{k} {v:.4g}" for k, v in report.info.items())
            typer.echo(
                f"{name}: {report.steps} steps x {settings.batch_size} voxels in {wall:.1f} s ({info}); "
                f"NLL {before['nll']:.4f} -> {after['nll']:.4f}, ECE {_percent(before['ece'])} -> {_percent(after['ece'])}, "
                f"argmax changed {_percent(after['argmax_changed'])} -> {paths[name]}"
            )
        if summary is not None:
            write_json(summary, record)
