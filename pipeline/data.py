"""``reliocc data``: generate the synthetic world, prepare a dataset folder, describe it, preview it."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from pipeline.options import ParamsPath, SetOverrides, load, progress_enabled, record_timing, reports_errors
from pipeline.params.data import DataParams

app = typer.Typer(help="Dataset commands: the synthetic SemanticKITTI-format world and real trees.", no_args_is_help=True)

OutDir = Annotated[Path | None, typer.Option("--out", help="Output folder (default: data.synthetic_dir).")]


@app.callback()
def _group() -> None:
    """Dataset commands: the synthetic SemanticKITTI-format world and real trees."""


def _generate(data: DataParams, out: Path) -> dict[str, Any]:
    from reliocc.data.synthetic.writer import generate_dataset
    from reliocc.outputs import check_output

    check_output(out, folder=True)
    config = data.synthetic
    started = time.perf_counter()
    if progress_enabled():
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        columns = (TextColumn("generating"), BarColumn(), TextColumn("{task.completed}/{task.total} jobs"),
                   TimeElapsedColumn(), TimeRemainingColumn())
        state: dict[str, Any] = {}

        def progress(done: int, total: int) -> None:
            if "bar" not in state:
                state["bar"] = Progress(*columns, transient=True)
                state["bar"].start()
                state["task"] = state["bar"].add_task("generate", total=total)
            state["bar"].update(state["task"], completed=done)

        try:
            manifest = generate_dataset(out, config, workers=data.workers, progress=progress)
        finally:
            if "bar" in state:
                state["bar"].stop()
    else:
        manifest = generate_dataset(out, config, workers=data.workers)
    frames = sum(s["frames"] for s in manifest["splits"].values())
    labelled = sum(s["labelled_frames"] for s in manifest["splits"].values())
    wall = time.perf_counter() - started
    record_timing("data", "generate", wall, frames=frames, workers=data.workers)
    typer.echo(f"wrote {out}: {frames} frames, {labelled} labelled, grid {'x'.join(map(str, manifest['grid']['shape']))} "
               f"in {wall:.1f} s; {manifest['content_hash']}")
    return manifest


@app.command()
@reports_errors
def generate(out: OutDir = None, params: ParamsPath = Path("params.yaml"), sets: SetOverrides = None) -> None:
    """Generate the synthetic street world as a SemanticKITTI tree with manifest.json."""
    p = load(params, sets, data=DataParams)
    _generate(p.data, out if out is not None else Path(p.data.synthetic_dir))


@app.command()
@reports_errors
def prepare(out: Annotated[Path, typer.Option("--out", help="Dataset folder to write.")],
            params: ParamsPath = Path("params.yaml"), sets: SetOverrides = None) -> None:
    """Make the dataset folder: the synthetic tree, or (data.root set) a manifest.json pointing at a real tree."""
    from reliocc.atomic import atomic_dir
    from reliocc.data.grid import VoxelGrid
    from reliocc.data.manifest import prepare_real_manifest, write_manifest
    from reliocc.outputs import check_output

    p = load(params, sets, data=DataParams)
    if p.data.root is None:
        _generate(p.data, out)
        return
    check_output(out, inputs=[p.data.root], folder=True)
    manifest = prepare_real_manifest(Path(p.data.root), p.data.splits.model_dump(), VoxelGrid())
    with atomic_dir(out) as tmp:
        write_manifest(tmp, manifest)
    typer.echo(f"wrote {out / 'manifest.json'} for the real tree {manifest['root']}; {manifest['content_hash']}")


def _summary(path: Path) -> dict[str, Any]:
    from reliocc.data.manifest import cameras_for, resolve_tree

    root, manifest = resolve_tree(path)
    order = ["train", "calib", "val"]
    rank = {name: i for i, name in enumerate(order)}
    splits = {k: manifest["splits"][k] for k in sorted(manifest["splits"], key=lambda k: (rank.get(k, len(order)), k))}
    return {"path": str(path), "kind": manifest.get("kind"), "root": str(root), "grid": manifest["grid"],
            "image_size": manifest.get("image_size"), "splits": splits, "cameras": cameras_for(root, manifest),
            "content_hash": manifest.get("content_hash"), "generator": manifest.get("generator")}


@app.command()
@reports_errors
def info(path: Annotated[Path, typer.Argument(help="Dataset folder (with manifest.json).")],
         as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False) -> None:
    """Splits, frame counts, grid and class histogram of a dataset folder."""
    summary = _summary(path)
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    from reliocc.classes import CLASS_NAMES

    console = Console()
    g = summary["grid"]
    console.print(f"[bold]{path}[/bold]: {summary['kind']} SemanticKITTI tree at {summary['root']}", soft_wrap=True)
    console.print(f"grid {'x'.join(map(str, g['shape']))} voxels of {g['voxel_size']:g} m from {g['origin']}; "
                  f"images {summary['image_size'] or 'as stored'}")
    console.print(f"content {summary['content_hash']}", soft_wrap=True)
    table = Table("split", "sequences", "frames", "labelled", "stereo (image_2 + image_3)")
    for split, s in summary["splits"].items():
        stereo = [seq for seq in s["sequences"] if "image_3" in summary["cameras"].get(seq, [])]
        cell = "every sequence" if len(stereo) == len(s["sequences"]) else (
            f"{len(stereo)} of {len(s['sequences'])}: " + (" ".join(stereo) or "none"))
        table.add_row(split, " ".join(s["sequences"]), str(s["frames"]), str(s["labelled_frames"]), cell)
    console.print(table)
    hist = {split: s.get("class_histogram") for split, s in summary["splits"].items()}
    if any(h for h in hist.values()):
        table = Table("class", *[f"{split} %valid" for split in hist], title="voxels per class (percent of valid voxels)")
        names = list(CLASS_NAMES) + ["ignore"]
        for name in names:
            row = []
            for h in hist.values():
                if not h:
                    row.append("-")
                    continue
                valid = sum(v for k, v in h.items() if k != "ignore")
                value = h[name] / max(valid, 1) * 100 if name != "ignore" else h[name] / max(valid + h["ignore"], 1) * 100
                row.append(f"{value:.3f}")
            table.add_row(name if name != "ignore" else "ignore (% of all)", *row)
        console.print(table)


@app.command()
@reports_errors
def preview(path: Annotated[Path | None, typer.Argument(help="Dataset folder (default: data.synthetic_dir).")] = None,
            out: Annotated[Path, typer.Option("--out", help="PNG to write.")] = Path("data/preview.png"),
            split: Annotated[str, typer.Option(help="Split to show.")] = "val",
            count: Annotated[int, typer.Option("--frames", min=1, max=12, help="Labelled frames to show.")] = 4,
            params: ParamsPath = Path("params.yaml"), sets: SetOverrides = None) -> None:
    """Write a PNG of a few frames beside top views of their voxel labels."""
    from reliocc.atomic import atomic_file
    from reliocc.data.manifest import grid_from_manifest, resolve_tree, splits_for
    from reliocc.data.preview import preview_figure
    from reliocc.data.semantickitti import frame_name, list_labelled_frames, read_image, read_voxels, sequence_dir
    from reliocc.errors import DataFormatError
    from reliocc.outputs import check_output

    if path is None:
        path = Path(load(params, sets, data=DataParams).data.synthetic_dir)
    root, manifest = resolve_tree(path)
    check_output(out, inputs=[path, root], folder=False)
    grid = grid_from_manifest(manifest)
    candidates = [(seq, f) for seq in splits_for(root, manifest, split) for f in list_labelled_frames(root, seq)]
    if not candidates:
        raise DataFormatError(f"{path}: split {split!r} has no labelled frames to preview")
    picks = [candidates[int(i)] for i in sorted(set(
        round(k * (len(candidates) - 1) / max(count - 1, 1)) for k in range(count)))]
    rows = []
    for seq, f in picks:
        folder = sequence_dir(root, seq)
        rows.append((f"{split} sequence {seq} frame {f}", read_image(folder / "image_2" / f"{frame_name(f)}.png"),
                     read_voxels(folder / "voxels" / frame_name(f), grid)))
    with atomic_file(out) as tmp:
        preview_figure(rows, str(tmp))
    typer.echo(f"wrote {out} ({len(rows)} frames of {split})")
