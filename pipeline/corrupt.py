"""``reliocc corrupt``: corrupt an image, a folder of frames, a dataset sequence, or a dataset's val split.

    reliocc corrupt INPUT OUTPUT --corruption fog --severity strong [--seed 0] [--depth PATH]
    reliocc corrupt preview INPUT OUTPUT.png
    reliocc corrupt list [--json]
    reliocc corrupt dataset --params P --condition fog-strong --data DATASET_DIR --out DIR

INPUT is an image, a folder of images, or a SemanticKITTI sequence folder (``sequences/SS`` with
``image_2/``; ``depth_2/`` and ``calib.txt`` are used when present). Every output is written
atomically, with the sampled parameter record beside it (``records.json``, or ``OUTPUT.json`` for
one image), from which ``corruptions.apply`` replays the output byte for byte.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated, Any

import typer
from typer.core import TyperGroup

import corruptions
from corruptions.base import to_jsonable
from corruptions.preview import contact_sheet
from pipeline.options import DataDir, ParamsPath, SetOverrides, fail, load, record_timing, reports_errors
from pipeline.params.corruptions import CorruptionsParams
from pipeline.params.data import DataParams
from reliocc.atomic import atomic_dir, write_json
from reliocc.data import corrupted as io


class DefaultApplyGroup(TyperGroup):
    """A group whose first argument, when it is no subcommand, starts the default ``apply`` command."""

    default_command = "apply"

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        if args and args[0] not in self.commands and args[0] not in ctx.help_option_names:
            args = [self.default_command, *args]
        return super().parse_args(ctx, args)


app = typer.Typer(
    cls=DefaultApplyGroup,
    help="Corrupt camera frames (frame drop, sunlight, fog, rain); `reliocc corrupt INPUT OUTPUT ...` runs `apply`.",
    no_args_is_help=True,
)

Input = Annotated[Path, typer.Argument(help="An image, a folder of images, or a sequence folder (sequences/SS).")]
Seed = Annotated[int | None, typer.Option("--seed", help="Corruption seed (default: corruptions.seed of the params).")]
Depth = Annotated[
    Path | None,
    typer.Option("--depth", help="Depth for INPUT: a file (.png uint16 mm or .npy metres) or a folder of them by frame name."),
]
SequenceId = Annotated[str | None, typer.Option("--sequence", help="Sequence id in the random key (default: folder name).")]


@app.command("apply")
@reports_errors
def apply_command(
    input_path: Input,
    output: Annotated[Path, typer.Argument(help="Output image (for one image) or folder (replaced).")],
    corruption: Annotated[str, typer.Option("--corruption", "-c", help="frame_drop, sunlight, fog, rain or clean.")],
    severity: Annotated[str | None, typer.Option("--severity", "-s", help="A level of the params, e.g. weak, strong.")] = None,
    seed: Seed = None,
    depth: Depth = None,
    sequence: SequenceId = None,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Corrupt INPUT into OUTPUT and write the parameter record beside it."""
    p = load(params, sets, corruptions=CorruptionsParams)
    severity_name, table = p.corruptions.severity(corruption, severity)
    source = io.discover(input_path, depth=depth, sequence=sequence)
    seed = p.corruptions.seed if seed is None else seed
    frames = sorted(source.images)
    if source.kind == "image":
        out, record = io.corrupt_window(source, frames, corruption, severity_name, table, seed)
        doc = corruptions.records_document(corruption, severity_name, table, seed, {source.sequence: record})
        io.write_single(output, out[0], doc)
    else:
        if output.exists() and not output.is_dir():
            raise fail(f"{output}: exists and is not a folder; a folder INPUT needs a folder OUTPUT")
        with atomic_dir(output) as tmp:
            record = io.corrupt_frames(
                source, frames, corruption, severity_name, table, seed,
                write=lambda f, image: io.write_image(tmp / source.names[f], image),
            )
            write_json(tmp / "records.json", corruptions.records_document(corruption, severity_name, table, seed, {source.sequence: record}))
    typer.echo(f"{corruptions.condition_name(corruption, severity_name)}: wrote {len(frames)} frame(s) to {output}")


@app.command("preview")
@reports_errors
def preview_command(
    input_path: Input,
    output: Annotated[Path, typer.Argument(help="PNG file to write.")],
    frames: Annotated[int, typer.Option("--frames", min=1, max=16, help="How many of the last frames of INPUT to show.")] = 3,
    panel_width: Annotated[int, typer.Option("--panel-width", min=32, help="Frames wider than this are scaled down to it (pixels).")] = 640,
    seed: Seed = None,
    depth: Depth = None,
    sequence: SequenceId = None,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Write one labelled grid PNG: clean and every condition of the params on the same frames."""
    p = load(params, sets, corruptions=CorruptionsParams)
    source = io.discover(input_path, depth=depth, sequence=sequence)
    seed = p.corruptions.seed if seed is None else seed
    shown = sorted(source.images)[-frames:]
    rows = []
    for condition in p.corruptions.conditions():
        name, severity_name, table = p.corruptions.condition(condition)
        out, record = io.corrupt_window(source, shown, name, severity_name, table, seed)
        labels = [f"#{f}" + ("  LOST" if lost else "") for f, lost in zip(shown, record.dropped())]
        rows.append((condition, out, labels))
    io.write_image(output, contact_sheet(rows, max_panel_width=panel_width))
    typer.echo(f"preview of {len(rows)} conditions x {len(shown)} frame(s) written to {output}")


@app.command("list")
@reports_errors
def list_command(
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Print the conditions and their parameters."""
    p = load(params, sets, corruptions=CorruptionsParams)
    listing: dict[str, Any] = {}
    for condition in p.corruptions.conditions():
        name, severity_name, table = p.corruptions.condition(condition)
        listing[condition] = {
            "corruption": name,
            "severity": severity_name,
            "description": corruptions.get(name).description,
            "parameters": to_jsonable(table),
        }
    if as_json:
        typer.echo(json.dumps({"seed": p.corruptions.seed, "conditions": listing}, indent=2))
        return
    typer.echo(f"seed: {p.corruptions.seed}")
    for condition, entry in listing.items():
        typer.echo(f"{condition:<20} {entry['description']}")
        for key, value in entry["parameters"].items():
            typer.echo(f"    {key:<26} {value}")


@app.command("dataset")
@reports_errors
def dataset_command(
    condition: Annotated[str, typer.Option("--condition", help="clean or <corruption>-<severity>, e.g. fog-strong.")],
    data: DataDir,
    out: Annotated[Path, typer.Option("--out", help="Output folder (replaced): OUT/sequences/SS/image_2/FFFFFF.png + records.json.")],
    seed: Seed = None,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Corrupt every image the val split's samples read (labelled frames and their window)."""
    p = load(params, sets, data=DataParams, corruptions=CorruptionsParams)
    corruption, severity_name, table = p.corruptions.condition(condition)
    start = time.perf_counter()
    count = io.corrupt_dataset(data, out, corruption=corruption, severity_name=severity_name, severity=table,
                               seed=p.corruptions.seed if seed is None else seed, window=p.data.window)
    wall = time.perf_counter() - start
    record_timing("corrupt", condition, wall, frames=count)
    typer.echo(f"{condition}: wrote {count} frames to {out} in {wall:.1f} s")
