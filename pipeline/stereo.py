"""``reliocc stereo``: classical stereo depth (OpenCV StereoSGBM) of rectified ``image_2`` / ``image_3`` pairs.

    reliocc stereo SEQUENCE_OR_FRAME OUT [--params P --set stereo.block_size=7 ...]
    reliocc stereo dataset --data data/dataset [--split train --split calib] --out data/stereo \\
        --diagnostics reports/stereo/train-calib.json

SEQUENCE_OR_FRAME is a SemanticKITTI sequence folder (``sequences/SS`` with ``image_2/``, ``image_3/``
and ``calib.txt``) or one ``image_2/FFFFFF.png`` of it. ``OUT`` gets ``stereo_2/FFFFFF.png`` (the
``depth_2`` format: uint16 mm along the ray, 0 = none) and ``preview/FFFFFF.png`` (coloured inverse
depth, black = none). ``dataset`` writes the stereo depth of every frame of the splits asked for
(``OUT/sequences/SS/stereo_2/``) and its diagnostics against the rendered depth (or the LiDAR voxels
of a real tree); each condition's val frames get theirs from ``reliocc corrupt dataset``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from pipeline.groups import DefaultApplyGroup
from pipeline.options import DataDir, Force, ParamsPath, SetOverrides, load, record_timing, reports_errors
from reliocc.stereo.settings import StereoSettings

app = typer.Typer(
    cls=DefaultApplyGroup,
    help="Stereo depth of rectified image_2 / image_3 pairs; `reliocc stereo INPUT OUT` runs `apply`.",
    no_args_is_help=True,
)


def _frames_of(input_path: Path) -> tuple[Path, list[int]]:
    """(sequence folder, frames) of a sequence folder or of one ``image_2`` frame in it (the folder given is read)."""
    from reliocc.data import semantickitti as sk
    from reliocc.errors import DataFormatError

    if input_path.is_file():
        if input_path.parent.name != "image_2" or not input_path.stem.isdigit():
            raise DataFormatError(f"{input_path}: expected a frame sequences/SS/image_2/FFFFFF.png of a stereo sequence")
        return input_path.parent.parent, [int(input_path.stem)]
    if (input_path / "image_2").is_dir():
        return input_path, sk.folder_frames(input_path)
    raise DataFormatError(f"{input_path}: neither a sequence folder (with image_2/) nor an image_2 frame")


@app.command("apply")
@reports_errors
def apply_command(
    input_path: Annotated[Path, typer.Argument(help="A sequence folder (sequences/SS) or one image_2/FFFFFF.png of it.")],
    output: Annotated[Path, typer.Argument(help="Output folder (replaced): stereo_2/ and preview/.")],
    force: Force = False,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Stereo depth of every pair of INPUT, with a coloured preview per frame."""
    from reliocc.atomic import atomic_dir
    from reliocc.data import semantickitti as sk
    from reliocc.outputs import check_output
    from reliocc.stereo.depth import stereo_depth
    from reliocc.stereo.preview import depth_preview

    p = load(params, sets, stereo=StereoSettings)
    folder, frames = _frames_of(input_path)
    sk.check_stereo_folder(folder, frames)
    calib = sk.read_calib(folder / "calib.txt")
    check_output(output, inputs=[input_path, folder], folder=True, force=force)
    start = time.perf_counter()
    with atomic_dir(output, force=force) as tmp:
        for frame in frames:
            name = f"{sk.frame_name(frame)}.png"
            left = sk.read_image(folder / "image_2" / name)
            right = sk.read_image(folder / "image_3" / name)
            depth, valid = stereo_depth(left, right, calib.K2, calib.stereo_baseline_m, p.stereo)
            sk.write_depth(tmp / "stereo_2" / name, depth)
            preview = tmp / "preview" / name
            preview.parent.mkdir(parents=True, exist_ok=True)
            sk.write_image(preview, depth_preview(depth, valid, p.stereo.max_depth_m))
    typer.echo(f"stereo: {len(frames)} pair(s) of {folder.name} in {time.perf_counter() - start:.1f} s -> {output}")


@app.command("dataset")
@reports_errors
def dataset_command(
    data: DataDir,
    out: Annotated[Path, typer.Option("--out", help="Output tree (replaced): OUT/sequences/SS/stereo_2/FFFFFF.png.")],
    diagnostics: Annotated[Path | None, typer.Option("--diagnostics", help="Diagnostics JSON (coverage, errors).")] = None,
    split: Annotated[list[str] | None, typer.Option("--split", help="Split to compute (repeatable; default: every split).")] = None,
    force: Force = False,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Stereo depth of every frame of the splits of a dataset folder (the clean frames)."""
    from reliocc.atomic import atomic_dir, write_json
    from reliocc.data import semantickitti as sk
    from reliocc.data.manifest import grid_from_manifest, resolve_tree, splits_for
    from reliocc.outputs import check_output
    from reliocc.stereo.tree import write_stereo_tree

    p = load(params, sets, stereo=StereoSettings)
    root, manifest = resolve_tree(data)
    splits = split or list(manifest["splits"])
    frames = {seq: sk.list_frames(root, seq) for name in splits for seq in splits_for(root, manifest, name)}
    check_output(out, inputs=[data, root], folder=True, force=force)
    if diagnostics is not None:
        check_output(diagnostics, inputs=[data, root, out], folder=False)
    start = time.perf_counter()
    with atomic_dir(out, force=force) as tmp:
        stereo = write_stereo_tree(root, root, frames, tmp, p.stereo, grid=grid_from_manifest(manifest))
    wall = time.perf_counter() - start
    document = stereo.document("+".join(splits), p.stereo)
    if diagnostics is not None:
        write_json(diagnostics, document)
    count = sum(len(f) for f in frames.values())
    record_timing("stereo", "-".join(splits), wall, frames=count)
    total = document["total"]
    typer.echo(f"stereo: {count} pairs of {len(frames)} sequences in {wall:.1f} s -> {out}; within 5 %: "
               f"{100 * total['within_5pct']:.1f} %, coverage {100 * total['coverage']:.1f} %, "
               f"median error {100 * total['median_relative_error']:.2f} %")
