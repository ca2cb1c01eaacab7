"""``reliocc data generate | prepare | info | preview`` through the root app."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pipeline.cli import app

ROOT = Path(__file__).resolve().parents[2]
TINY = str(ROOT / "configs" / "tiny.yaml")
SMALL = ["--set", "data.synthetic.sequences={train: 1, calib: 1, val: 1}", "--set", "data.synthetic.frames_per_sequence=6",
         "--set", "data.synthetic.first_label=0",
         "--set", "data.synthetic.image_width=160", "--set", "data.synthetic.image_height=48",
         "--set", "data.workers=1"]


def _run(*args: str):
    return CliRunner().invoke(app, list(args))


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "synthetic"
    result = _run("data", "generate", "--params", TINY, "--out", str(out), *SMALL)
    assert result.exit_code == 0, result.output
    assert "18 frames, 6 labelled, grid 64x64x8" in result.output
    return out


def test_generate_writes_a_tree_info_reads(generated: Path) -> None:
    assert (generated / "manifest.json").is_file() and (generated / "sequences/02/voxels/000005.label").is_file()
    result = _run("data", "info", str(generated))
    assert result.exit_code == 0, result.output
    assert "64x64x8" in result.output and "train" in result.output and "road" in result.output
    as_json = _run("data", "info", str(generated), "--json")
    summary = json.loads(as_json.output)
    assert summary["splits"]["val"]["sequences"] == ["02"] and summary["splits"]["train"]["labelled_frames"] == 2
    assert summary["grid"]["shape"] == [64, 64, 8] and summary["content_hash"].startswith("sha256:")
    assert list(summary["splits"]) == ["train", "calib", "val"]
    assert summary["cameras"]["02"] == ["image_2", "image_3"] and "every sequence" in result.output


def test_info_says_which_sequences_lack_the_right_camera(generated: Path, tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / "tree"
    shutil.copytree(generated, copy)
    shutil.rmtree(copy / "sequences" / "02" / "image_3")
    (copy / "manifest.json").write_text(json.dumps({**json.loads((copy / "manifest.json").read_text()), "cameras": {}}))
    summary = json.loads(_run("data", "info", str(copy), "--json").output)
    assert summary["cameras"]["02"] == ["image_2"] and summary["cameras"]["00"] == ["image_2", "image_3"]
    assert "0 of 1: none" in _run("data", "info", str(copy)).output  # the val split's one sequence


def test_preview_writes_a_png(generated: Path, tmp_path: Path) -> None:
    out = tmp_path / "preview.png"
    result = _run("data", "preview", str(generated), "--out", str(out), "--frames", "2", "--params", TINY)
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


def test_prepare_synthetic_is_the_generated_tree(tmp_path: Path) -> None:
    one = [*SMALL, "--set", "data.synthetic.sequences={train: 0, calib: 0, val: 1}", "--set",
           "data.synthetic.frames_per_sequence=1"]
    assert _run("data", "prepare", "--params", TINY, "--out", str(tmp_path / "dataset"), *one).exit_code == 0
    assert _run("data", "generate", "--params", TINY, "--out", str(tmp_path / "generated"), *one).exit_code == 0
    a = json.loads((tmp_path / "generated" / "manifest.json").read_text())
    b = json.loads((tmp_path / "dataset" / "manifest.json").read_text())
    assert a["content_hash"] == b["content_hash"] and b["splits"]["val"]["labelled_frames"] == 1


def test_prepare_real_tree_writes_only_a_manifest(generated: Path, tmp_path: Path) -> None:
    real = tmp_path / "kitti"
    shutil.copytree(generated / "sequences/02", real / "sequences/08")
    shutil.copytree(generated / "sequences/00", real / "sequences/00")
    out = tmp_path / "dataset"
    sets = ["--set", f"data.root={real}", "--set", "data.splits.train=['00']", "--set", "data.splits.calib=[]",
            "--set", "data.splits.val=['08']"]
    result = _run("data", "prepare", "--params", TINY, "--out", str(out), *sets)
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == [".reliocc-output", "manifest.json"]
    info = json.loads(_run("data", "info", str(out), "--json").output)
    assert info["kind"] == "real" and info["root"] == str(real.resolve()) and info["splits"]["val"]["frames"] == 6


def test_prepare_errors_are_one_line(tmp_path: Path) -> None:
    missing = _run("data", "prepare", "--params", TINY, "--out", str(tmp_path / "d"), "--set", f"data.root={tmp_path / 'none'}")
    assert missing.exit_code == 1
    assert "error: data.root" in missing.output and "folder not found" in missing.output
    (tmp_path / "kitti/sequences/08/image_2").mkdir(parents=True)
    no_labels = _run("data", "prepare", "--params", TINY, "--out", str(tmp_path / "d"),
                     "--set", f"data.root={tmp_path / 'kitti'}", "--set", "data.splits.train=[]",
                     "--set", "data.splits.calib=[]", "--set", "data.splits.val=['08']")
    assert no_labels.exit_code == 1 and "calib.txt" in no_labels.output
    assert not (tmp_path / "d").exists()


def test_info_of_a_folder_without_manifest_fails_cleanly(tmp_path: Path) -> None:
    result = _run("data", "info", str(tmp_path))
    assert result.exit_code == 1 and "no manifest" in result.output and result.output.count("\n") == 1


def test_bad_params_are_reported(tmp_path: Path) -> None:
    result = _run("data", "generate", "--params", TINY, "--out", str(tmp_path / "x"), "--set", "data.synthetic.grid=[64, 64, 6]")
    assert result.exit_code == 1 and "non-cubic" in result.output
    result = _run("data", "generate", "--params", TINY, "--set", "data.synthetic.workerz=2")
    assert result.exit_code == 1 and "data.synthetic.workerz" in result.output


def test_real_val_sequence_without_labels_is_refused(generated: Path, tmp_path: Path) -> None:
    real = tmp_path / "kitti"
    shutil.copytree(generated / "sequences/00", real / "sequences/00")
    shutil.copytree(generated / "sequences/02", real / "sequences/08")
    shutil.rmtree(real / "sequences/08/voxels")
    out = tmp_path / "dataset"
    result = _run("data", "prepare", "--params", TINY, "--out", str(out), "--set", f"data.root={real}",
                  "--set", "data.splits.train=['00']", "--set", "data.splits.calib=[]", "--set", "data.splits.val=['08']")
    assert result.exit_code == 1 and result.output.count("\n") == 1, result.output
    assert "08" in result.output and "label" in result.output
    assert not out.exists()
