"""The corruption preview shows each condition at the resolution the models see, beside the stored frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from typer.testing import CliRunner

from pipeline.cli import app
from pipeline.corrupt import sheet_with_model_view
from reliocc.data import semantickitti as sk
from reliocc.data.preview import model_input_view

ROOT = Path(__file__).resolve().parents[2]


def frames(count: int, height: int, width: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (count, height, width, 3), dtype=np.uint8)


def test_model_input_view_is_the_datasets_resize_enlarged_by_nearest() -> None:
    image = frames(1, 185, 610)[0]
    view = model_input_view(image, (320, 96), zoom=3)
    assert view.shape == (96 * 3, 320 * 3, 3)
    expected = cv2.resize(image, (320, 96), interpolation=cv2.INTER_AREA)  # as OccupancyDataset resizes
    assert np.array_equal(view[::3, ::3], expected)
    assert np.array_equal(view[1::3, 2::3], expected)  # every model pixel is a 3x3 block
    same = frames(1, 96, 320)[0]
    assert np.array_equal(model_input_view(same, (320, 96), zoom=1), same)  # already the model's size


def test_sheet_adds_the_last_frame_at_model_resolution_per_row() -> None:
    rows = [(name, frames(3, 185, 610, seed), ["#1", "#2", "#3"]) for seed, name in enumerate(("clean", "fog-strong"))]
    sheet = sheet_with_model_view(rows, image_size=(320, 96), zoom=2, max_panel_width=400)
    bar, gap = 22, 4  # label bar and gap of corruptions.preview
    stored_w, stored_h = 400, round(185 * 400 / 610)
    row_h = max(stored_h, 96 * 2) + bar
    assert sheet.shape == (2 * row_h + gap, 3 * stored_w + 2 * gap + gap + 640, 3)
    x0 = 3 * stored_w + 3 * gap
    for r, (_, stack, _) in enumerate(rows):
        top = r * (row_h + gap) + bar
        panel = sheet[top:top + 192, x0:x0 + 640]
        assert np.array_equal(panel[::2, ::2], cv2.resize(stack[-1], (320, 96), interpolation=cv2.INTER_AREA))


def test_preview_command_adds_the_model_view_when_asked(tmp_path: Path) -> None:
    images = tmp_path / "images"
    stack = frames(2, 185, 610, seed=3)
    for i, image in enumerate(stack):
        sk.write_image(images / f"{i:06d}.png", image)
    params = ROOT / "configs" / "tiny.yaml"  # data.image_size: [320, 96]
    out = tmp_path / "preview.png"
    result = CliRunner().invoke(app, ["corrupt", "preview", str(images), str(out), "--frames", "1", "--panel-width",
                                      "400", "--model-zoom", "2", "--flat-road-depth", "--params", str(params)])
    assert result.exit_code == 0, result.output
    sheet = sk.read_image(out)
    assert sheet.shape[1] == 400 + 4 + 640
    clean = sheet[22:22 + 192, 404:404 + 640]  # the first row is clean: the stored frame as the model sees it
    assert np.array_equal(clean[::2, ::2], cv2.resize(stack[-1], (320, 96), interpolation=cv2.INTER_AREA))
    plain = CliRunner().invoke(app, ["corrupt", "preview", str(images), str(tmp_path / "plain.png"), "--frames", "1",
                                     "--panel-width", "400", "--flat-road-depth", "--params", str(params)])
    assert plain.exit_code == 0 and sk.read_image(tmp_path / "plain.png").shape[1] == 400  # off by default
