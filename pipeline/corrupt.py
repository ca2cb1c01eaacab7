"""``reliocc corrupt``: corrupt an image, a folder of frames, a dataset sequence, or a dataset's val split.

    reliocc corrupt INPUT OUTPUT --corruption fog --severity strong [--seed 0] [--depth PATH] [--backend kornia]
    reliocc corrupt INPUT OUTPUT -c fog-strong                 # a condition name works as well
    reliocc corrupt preview INPUT OUTPUT.png
    reliocc corrupt list [--json]
    reliocc corrupt dataset --params P --condition fog-strong --data DATASET_DIR --out DIR

INPUT is an image, a folder of images, or a SemanticKITTI sequence folder (``sequences/SS`` with
``image_2/``; ``image_3/``, ``depth_2/``, ``depth_3/`` and ``calib.txt`` are used when present). Every
output is checked before any work (never an input, inside one or holding one; never a folder
reliocc did not write, unless ``--force``; writable) and written atomically, with the sampled
parameter record beside it (``records.json``, or ``OUTPUT.json`` for one image ``OUTPUT.png``), from
which ``corruptions.apply`` replays the output byte for byte. Fog and rain need depth: the input's
own, ``--depth``, the clean stereo pair's, or (only with ``--flat-road-depth``) the depth-free model;
the records say which (``reliocc.conditions.depth``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

import corruptions
from corruptions.api import check_backend
from corruptions.errors import BadParameter
from corruptions.base import to_jsonable
from corruptions.preview import BACKGROUND, GAP_PX, contact_sheet
from pipeline.groups import DefaultApplyGroup
from pipeline.options import DataDir, Force, ParamsPath, SetOverrides, load, record_timing, reports_errors, resolve_device
from pipeline.params.corruptions import CorruptionsParams
from pipeline.params.data import DataParams
from reliocc.stereo.settings import StereoSettings
from reliocc.atomic import atomic_dir, write_json
from reliocc.conditions import frames as io
from reliocc.conditions.sources import discover, sequence_sources
from reliocc.conditions.tree import records_with_depth, write_condition
from reliocc.data.manifest import resolve_tree
from reliocc.data.preview import model_input_view
from reliocc.outputs import check_output


app = typer.Typer(
    cls=DefaultApplyGroup,
    help="Corrupt camera frames (frame drop, sunlight, fog, rain); `reliocc corrupt INPUT OUTPUT ...` runs `apply`.",
    no_args_is_help=True,
)

Input = Annotated[Path, typer.Argument(help="An image, a folder of images, or a sequence folder (sequences/SS).")]
Seed = Annotated[int | None, typer.Option("--seed", help="Corruption seed (default: corruptions.seed of the params).")]
Depth = Annotated[
    Path | None,
    typer.Option("--depth", help="Depth for INPUT: a file (.png uint16 mm or .npy metres) for one image; a folder of "
                 "them by frame name; for a sequence a folder with depth_2/ (and depth_3/)."),
]
FlatRoad = Annotated[bool, typer.Option("--flat-road-depth", help="Where no depth can be had, use the corruptions' "
                                        "depth-free model (flat road, horizon and above at a fixed distance).")]
SequenceId = Annotated[str | None, typer.Option("--sequence", help="Sequence id in the random key (default: folder name).")]
Backend = Annotated[str | None, typer.Option("--backend", help="opencv (numpy reference) or kornia (torch; default: "
                                             "corruptions.backend of the params).")]


def condition_options(p: Any, corruption: str, severity: str | None) -> tuple[str, str, Any]:
    """(corruption, severity name, table) from ``-c`` and ``-s``; ``-c`` may be a condition name (``fog-strong``)."""
    if severity is None and "-" in corruption:
        return p.corruptions.condition(corruption)
    return (corruption, *p.corruptions.severity(corruption, severity))


@app.command("apply")
@reports_errors
def apply_command(
    input_path: Input,
    output: Annotated[Path, typer.Argument(help="Output image (for one image) or folder (replaced).")],
    corruption: Annotated[str, typer.Option("--corruption", "-c", help="frame_drop, sunlight, fog, rain or clean; or a "
                                            "condition such as fog-strong.")],
    severity: Annotated[str | None, typer.Option("--severity", "-s", help="A level of the params, e.g. weak, strong.")] = None,
    seed: Seed = None,
    depth: Depth = None,
    flat_road: FlatRoad = False,
    sequence: SequenceId = None,
    backend: Backend = None,
    force: Force = False,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Corrupt INPUT into OUTPUT and write the parameter record beside it (a sequence: every camera)."""
    p = load(params, sets, device=str, corruptions=CorruptionsParams, stereo=StereoSettings)
    corruption, severity_name, table = condition_options(p, corruption, severity)
    condition = corruptions.condition_name(corruption, severity_name)
    seed = p.corruptions.seed if seed is None else seed
    backend = backend or p.corruptions.backend
    check_backend(backend, None)
    device = corruption_device(backend, p.device)
    needs_depth = corruptions.get(corruption).uses_depth
    source = discover(input_path, depth=depth, sequence=sequence, needs_depth=needs_depth, flat_road=flat_road,
                      stereo=p.stereo)
    frames = sorted(source.images)
    if source.kind == "image":
        io.check_single_output(output)
        for target in (output, io.record_path(output)):
            check_output(target, inputs=[input_path, depth], folder=False)
        out, record = io.corrupt_window(source, frames, corruption, severity_name, table, seed, backend=backend, device=device)
        doc = corruptions.records_document(corruption, severity_name, table, seed, {source.sequence: record})
        io.write_single(output, out[0], records_with_depth({**doc, "backend": backend}, {source.sequence: {source.camera: source}}))
        typer.echo(f"{condition}: wrote 1 frame to {output} ({backend}; depth: {source.depth_source.kind})")
        return
    check_output(output, inputs=[input_path, source.path, depth], folder=True, force=force)
    sources = (sequence_sources(source.path, sequence=source.sequence, depth=depth, needs_depth=needs_depth,
                                flat_road=flat_road, stereo=p.stereo)
               if source.kind == "sequence" else {source.camera: source})
    with atomic_dir(output, force=force) as tmp:
        records = {
            camera: io.corrupt_frames(
                camera_source, sorted(camera_source.images), corruption, severity_name, table, seed, backend=backend,
                device=device, write=lambda f, image, s=camera_source: io.write_image(tmp / s.names[f], image),
            )
            for camera, camera_source in sources.items()
        }
        doc = corruptions.records_document(corruption, severity_name, table, seed, {source.sequence: records})
        write_json(tmp / "records.json", records_with_depth({**doc, "backend": backend}, {source.sequence: sources}))
    depth_kinds = ", ".join(f"{camera} {s.depth_source.kind}" for camera, s in sources.items())
    typer.echo(f"{condition}: wrote {len(frames)} frame(s) x {len(sources)} camera(s) to {output} "
               f"({backend}; depth: {depth_kinds})")


@app.command("preview")
@reports_errors
def preview_command(
    input_path: Input,
    output: Annotated[Path, typer.Argument(help="PNG file to write.")],
    frames: Annotated[int, typer.Option("--frames", min=1, max=16, help="How many of the last frames of INPUT to show.")] = 3,
    panel_width: Annotated[int, typer.Option("--panel-width", min=32, help="Frames wider than this are scaled down to it (pixels).")] = 640,
    model_zoom: Annotated[int, typer.Option("--model-zoom", min=0, max=8, help="End each row with its last frame at "
                                            "the models' resolution (data.image_size), enlarged this many times by nearest "
                                            "neighbour; 0: leave it out.")] = 0,
    seed: Seed = None,
    depth: Depth = None,
    flat_road: FlatRoad = False,
    sequence: SequenceId = None,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Write one labelled grid PNG: clean and every condition of the params on the same frames (with
    ``--model-zoom``, each row ending with its last frame as the models see it)."""
    p = load(params, sets, corruptions=CorruptionsParams, data=DataParams, stereo=StereoSettings)
    conditions = [p.corruptions.condition(c) for c in p.corruptions.conditions()]
    source = discover(input_path, depth=depth, sequence=sequence, needs_depth=any(corruptions.get(c).uses_depth for c, _, _ in conditions),
                      flat_road=flat_road, stereo=p.stereo)
    check_output(output, inputs=[input_path, source.path, depth], folder=False)
    seed = p.corruptions.seed if seed is None else seed
    shown = sorted(source.images)[-frames:]
    rows = []
    for condition, (name, severity_name, table) in zip(p.corruptions.conditions(), conditions):
        out, record = io.corrupt_window(source, shown, name, severity_name, table, seed)
        labels = [f"#{f}" + ("  LOST" if lost else "") for f, lost in zip(shown, record.dropped())]
        rows.append((condition, out, labels))
    if model_zoom:
        sheet = sheet_with_model_view(rows, image_size=tuple(p.data.image_size), zoom=model_zoom, max_panel_width=panel_width)
    else:
        sheet = contact_sheet(rows, max_panel_width=panel_width)
    io.write_image(output, sheet)
    typer.echo(f"preview of {len(rows)} conditions x {len(shown)} frame(s) written to {output}")


def _pad(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """``image`` (H, W, 3) uint8 at the top left of a ``height`` x ``width`` canvas of the sheet's background."""
    canvas = np.full((height, width, 3), BACKGROUND, dtype=np.uint8)
    canvas[: image.shape[0], : image.shape[1]] = image
    return canvas


def sheet_with_model_view(rows: list, *, image_size: tuple[int, int], zoom: int, max_panel_width: int) -> np.ndarray:
    """The contact sheet of ``rows`` = [(condition, frames (T, H, W, 3) uint8, T labels)], each row followed by
    its last frame as the models see it (``model_input_view``: resized to ``image_size`` (W, H) with INTER_AREA,
    enlarged ``zoom`` times by nearest neighbour); (H', W', 3) uint8."""
    width, height = image_size
    lines = []
    for condition, frames, labels in rows:
        stored = contact_sheet([(condition, frames, labels)], max_panel_width=max_panel_width)
        view = model_input_view(frames[-1], image_size, zoom)
        label = f"{labels[-1]}  model input {width}x{height}" + (f", x{zoom} nearest" if zoom > 1 else "")
        model = contact_sheet([(condition, view[None], [label])], max_panel_width=view.shape[1])
        tall = max(stored.shape[0], model.shape[0])
        gap = np.full((tall, GAP_PX, 3), BACKGROUND, dtype=np.uint8)
        lines.append(np.concatenate([_pad(stored, tall, stored.shape[1]), gap, _pad(model, tall, model.shape[1])], axis=1))
    wide = max(line.shape[1] for line in lines)
    out = []
    for line in lines:
        out += [_pad(line, line.shape[0], wide), np.full((GAP_PX, wide, 3), BACKGROUND, dtype=np.uint8)]
    return np.concatenate(out[:-1], axis=0)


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
    out: Annotated[Path, typer.Option("--out", help="Output tree (replaced): sequences/SS/image_2|image_3|stereo_2/, records.json.")],
    diagnostics: Annotated[Path | None, typer.Option("--diagnostics", help="Stereo diagnostics JSON of the corrupted pairs.")] = None,
    seed: Seed = None,
    force: Force = False,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Corrupt both cameras of every frame the val split's samples read, then their stereo depth."""
    p = load(params, sets, device=str, data=DataParams, corruptions=CorruptionsParams, stereo=StereoSettings)
    corruption, severity_name, table = p.corruptions.condition(condition)
    root, _ = resolve_tree(data)
    check_output(out, inputs=[data, root], folder=True, force=force)
    if diagnostics is not None:
        check_output(diagnostics, inputs=[data, root, out], folder=False)
    start = time.perf_counter()
    frames, stereo = write_condition(
        data, out, corruption=corruption, severity_name=severity_name, severity=table,
        seed=p.corruptions.seed if seed is None else seed, window=p.data.window, stereo=p.stereo,
        backend=p.corruptions.backend, device=corruption_device(p.corruptions.backend, p.device), force=force,
    )
    wall = time.perf_counter() - start
    document = stereo.document(condition, p.stereo)
    if diagnostics is not None:
        write_json(diagnostics, document)
    count = sum(len(f) for f in frames.values())
    record_timing("corrupt", condition, wall, frames=count)
    total = document["total"]
    typer.echo(f"{condition}: {count} frames x 2 cameras corrupted ({p.corruptions.backend}) with their stereo depth in "
               f"{wall:.1f} s -> {out}; stereo within 5 %: {100 * total['within_5pct']:.1f} %, "
               f"coverage {100 * total['coverage']:.1f} %")


def corruption_device(backend: str, device: str) -> str | None:
    """The torch device of the kornia backend (``device`` of the params, ``auto`` resolved); None for opencv."""
    return resolve_device(device) if backend == "kornia" else None


Jobs = Annotated[int, typer.Option("--jobs", min=1, help="Processes sharing the frames (the bytes do not depend on it).")]
RootArg = Annotated[Path, typer.Option("--root", help="The clean SemanticKITTI tree (holds sequences/) the records were made from.")]


def _tree_root(path: Path) -> Path:
    """A SemanticKITTI root (``sequences/``) or a dataset folder (its manifest's tree)."""
    if (path / "manifest.json").is_file():
        return resolve_tree(path)[0]
    if not (path / "sequences").is_dir():
        from reliocc.errors import DataFormatError

        raise DataFormatError(f"{path}: not a SemanticKITTI tree (no sequences/ folder) nor a dataset folder (manifest.json)")
    return path


def _default_sequences(root: Path, given: Path, p: Any) -> list[str]:
    """The val sequences: of the manifest when ``given`` is a dataset folder, else ``data.splits.val`` (08)."""
    from reliocc.data.manifest import splits_for

    if (given / "manifest.json").is_file():
        return splits_for(root, resolve_tree(given)[1], "val")
    return list(p.data.splits.val)


@app.command("tree")
@reports_errors
def tree_command(
    root: Annotated[Path, typer.Argument(help="A SemanticKITTI tree (holds sequences/) or a dataset folder.")],
    out: Annotated[Path, typer.Argument(help="Gets one drop-in SemanticKITTI root per condition: OUT/<condition>/.")],
    condition: Annotated[list[str] | None, typer.Option("--condition", help="A condition (repeatable; default: every "
                                                        "condition of evaluate.conditions, clean included).")] = None,
    sequences: Annotated[list[str] | None, typer.Option("--sequences", help="A sequence (repeatable; default: the val "
                                                        "sequences, 08 on a real tree).")] = None,
    jobs: Jobs = 1,
    backend: Backend = None,
    cameras: Annotated[list[int] | None, typer.Option("--cameras", help="2 and 3 (default: both; stereo models and "
                                                      "the stereo depth need both), or 2 alone.")] = None,
    force: Force = False,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """SemanticKITTI-C: every frame of the chosen sequences, both cameras, under every condition, in the
    original layout (labels linked), with records that replay and verify it (docs/semantickitti-c.md)."""
    from pipeline.params import read_tree
    from reliocc.conditions.tree import Condition, write_trees
    from reliocc.data import semantickitti as sk
    from reliocc.outputs import check_separate

    p = load(params, sets, device=str, data=DataParams, corruptions=CorruptionsParams, stereo=StereoSettings)
    tree = _tree_root(root)
    names = condition or list((read_tree(params, sets or []).get("evaluate") or {}).get("conditions") or {})
    chosen = [Condition(name=corruptions.condition_name(c, s), corruption=c, severity_name=s, table=t)
              for c, s, t in (p.corruptions.condition(name) for name in names)]
    camera_ids = cameras or [2, 3]
    if sorted(set(camera_ids)) not in ([2], [2, 3]):
        raise BadParameter(f"--cameras must be 2 and 3, or 2 alone; got {camera_ids}")
    camera_names = [sk.CAMERAS[0]] if camera_ids == [2] else list(sk.CAMERAS)
    seqs = sequences or _default_sequences(tree, root, p)
    frames = {s: sk.folder_frames(sk.sequence_dir(tree, s)) for s in seqs if sk.sequence_dir(tree, s).is_dir()}
    missing = [s for s in seqs if s not in frames]
    if missing:
        from reliocc.errors import DataFormatError

        raise DataFormatError(f"{sk.sequence_dir(tree, missing[0])}: sequence {missing[0]} not found in {tree}")
    backend = backend or p.corruptions.backend
    check_backend(backend, None)
    check_separate(out, [root, tree])
    outs = {c.name: out / c.name for c in chosen}
    for folder in outs.values():
        check_output(folder, inputs=[root, tree], folder=True, force=force)
    start = time.perf_counter()
    write_trees(tree, outs, chosen, frames, seed=p.corruptions.seed, backend=backend,
                device=corruption_device(backend, p.device), stereo=p.stereo, cameras=camera_names, jobs=jobs, force=force)
    wall = time.perf_counter() - start
    count = sum(len(f) for f in frames.values())
    typer.echo(f"{len(chosen)} condition(s) x {count} frames x {len(camera_names)} camera(s) of {', '.join(frames)} "
               f"({backend}, {jobs} job(s)) in {wall:.1f} s -> {out}/{{{','.join(outs)}}}")


@app.command("replay")
@reports_errors
def replay_command(
    records: Annotated[Path, typer.Argument(help="A corrupted tree's records.json (or the tree).")],
    root: RootArg,
    out: Annotated[Path, typer.Option("--out", help="Where to rebuild the tree (replaced).")],
    jobs: Jobs = 1,
    force: Force = False,
) -> None:
    """Rebuild a corrupted tree from its records and the clean tree, byte for byte."""
    from reliocc.conditions.replay import read_tree_records, replay_tree

    tree = _tree_root(root)
    stored = read_tree_records(records)
    check_output(out, inputs=[root, tree, stored.path.parent], folder=True, force=force)
    start = time.perf_counter()
    replay_tree(stored.path, tree, out, jobs=jobs, force=force)
    count = sum(len(f) for f in stored.frames.values())
    typer.echo(f"{stored.condition.name}: {count} frames x {len(stored.cameras)} camera(s) rebuilt from {stored.path} "
               f"in {time.perf_counter() - start:.1f} s -> {out}; every image matches its record")


@app.command("verify")
@reports_errors
def verify_command(
    folder: Annotated[Path, typer.Argument(help="A corrupted tree (OUT/<condition>) written by `corrupt tree` or `replay`.")],
    root: RootArg,
    jobs: Jobs = 1,
) -> None:
    """Check a corrupted tree against its records and the clean tree (exit 1 naming the first problem)."""
    from corruptions.torch_ops import PARITY_TOLERANCE
    from reliocc.conditions.replay import verify_tree

    start = time.perf_counter()
    result = verify_tree(folder, _tree_root(root), jobs=jobs)
    stored = result.records
    count = sum(len(f) for f in stored.frames.values())
    how = ("hashes, regenerated bytes" if result.exact else
           f"regenerated pixels within {PARITY_TOLERANCE} grey levels (kornia is not byte-exact across instruction sets; "
           f"{result.within_tolerance} image(s) differ within it)")
    typer.echo(f"{stored.condition.name}: verified {count} frames x {len(stored.cameras)} camera(s) of {folder} "
               f"({how}, not clean) in {time.perf_counter() - start:.1f} s")
