"""``reliocc evaluate calibrated``: every offline calibrator of ``evaluate.calibrators`` under one condition.

    reliocc evaluate calibrated --checkpoint models/baseline.pt --calibrators-dir models/offline \\
        --data data/dataset [--images data/corrupted/fog-strong] --condition fog-strong \\
        --out-dir reports/metrics/offline/fog-strong [--samples-dir artifacts/samples/offline/fog-strong]

The frozen baseline runs once per batch; each calibrator's probabilities stream into its own
metrics, written as ``OUT_DIR/<method>.json`` (and ``SAMPLES_DIR/<method>.npz``). Both folders are
replaced whole and atomically, so a stage killed half-way leaves no half-written result.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeline.options import ParamsPath, SetOverrides, load, reports_errors
from pipeline.params import ParamsError

BASE_MODEL = "baseline"


def register(app: typer.Typer) -> None:
    """Add the ``calibrated`` command to the ``evaluate`` group."""

    @app.command("calibrated")
    @reports_errors
    def calibrated_command(
        checkpoint: Annotated[Path, typer.Option("--checkpoint", help="The frozen baseline's checkpoint.")],
        out_dir: Annotated[Path, typer.Option("--out-dir", help="Folder of <method>.json metrics (replaced whole).")],
        params: ParamsPath = Path("params.yaml"),
        sets: SetOverrides = None,
        calibrators_dir: Annotated[Path, typer.Option("--calibrators-dir", help="Folder of <method>.pt calibrators.")] = Path(
            "models/offline"
        ),
        data: Annotated[Path, typer.Option("--data", help="Dataset folder (holds manifest.json).")] = Path("data/dataset"),
        images: Annotated[Path | None, typer.Option("--images", help="Corrupted copy of the val images (default: clean).")] = None,
        condition: Annotated[str, typer.Option("--condition", help="Condition name recorded in the JSON.")] = "clean",
        samples_dir: Annotated[Path | None, typer.Option("--samples-dir", help="Folder of <method>.npz samples.")] = None,
    ) -> None:
        """Evaluate every calibrator of evaluate.calibrators on the frozen baseline under one condition."""
        from pipeline.evaluate_model import print_table, run_heads
        from reliocc.atomic import atomic_dir, write_json
        from reliocc.engine import save_samples_npz

        p = load(params, sets)
        if not p.evaluate.calibrators:
            raise ParamsError("evaluate.calibrators is empty: nothing to evaluate")
        paths = {name: calibrators_dir / f"{name}.pt" for name in p.evaluate.calibrators}
        documents, samples, wall = run_heads(
            p, model=BASE_MODEL, checkpoint=checkpoint, data=data, images=images, condition=condition,
            calibrator_paths=paths, with_samples=samples_dir is not None,
        )
        documents.pop(BASE_MODEL)  # the raw baseline is evaluate@baseline-<condition>'s file
        with atomic_dir(out_dir) as tmp:
            for name, document in documents.items():
                write_json(tmp / f"{name}.json", document)
        if samples_dir is not None:
            with atomic_dir(samples_dir) as tmp:
                for name, arrays in samples.items():
                    save_samples_npz(tmp / f"{name}.npz", arrays)
        print_table({name: d["metrics"] for name, d in documents.items()}, condition)
        typer.echo(f"{len(documents)} calibrators in {wall:.1f} s -> {out_dir}")
