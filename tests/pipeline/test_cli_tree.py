"""SemanticKITTI-C: ``reliocc corrupt tree`` writes drop-in corrupted roots, ``replay`` rebuilds them from
their records byte for byte, ``verify`` checks them; on our world and on a real-format tree (no rendered
depth: the stereo depth of the clean pair)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pipeline.cli import app
from reliocc.conditions import tree as tree_module
from reliocc.data import semantickitti as sk
from reliocc.data.dataset import open_split
from reliocc.data.manifest import write_manifest
from tests.pipeline.test_cli_corrupt import PARAMS_FILE, error_line
from tests.pipeline.test_cli_outputs import MANIFEST, hashes, write_tree

ROOT = Path(__file__).resolve().parents[2]
CONDITIONS = ("fog-strong", "frame_drop-strong")


def run(*args: str):
    return CliRunner().invoke(app, ["corrupt", *args, "--params", str(PARAMS_FILE)])


def run_plain(*args: str):
    return CliRunner().invoke(app, ["corrupt", *args])


@pytest.fixture(params=["world", "real"])
def clean_tree(request, tmp_path: Path) -> Path:
    """Our generator's world (rendered depth) or a real-format tree (no depth_2/: stereo of the clean pair)."""
    if request.param == "world":
        from tests.corruptions.scene import synthetic_tree

        root = tmp_path / "world"
        shutil.copytree(synthetic_tree(), root)
        return root
    root = tmp_path / "kitti"
    write_tree(root, depth=False, frames=9, labels=(256, 256, 32))  # a download's tree: no manifest, its grid
    (root / "sequences" / "08" / "times.txt").write_text("".join(f"{0.1 * i:.6e}\n" for i in range(9)))
    return root


def tree_args(root: Path, out: Path, *extra: str) -> list[str]:
    args = ["tree", str(root), str(out)]
    for condition in CONDITIONS:
        args += ["--condition", condition]
    seq = sorted(p.name for p in (root / "sequences").iterdir())[0]
    return [*args, "--sequences", seq, *extra]


def test_tree_is_a_drop_in_root_and_independent_of_jobs(clean_tree: Path, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(tree_module, "CHUNK_FRAMES", 3)  # several chunks, so two processes share the frames
    one, two = tmp_path / "one", tmp_path / "two"
    first = run(*tree_args(clean_tree, one, "--jobs", "1"))
    assert first.exit_code == 0, first.output
    second = run(*tree_args(clean_tree, two, "--jobs", "2"))
    assert second.exit_code == 0, second.output
    assert hashes(one) == hashes(two)
    seq = sorted(p.name for p in (clean_tree / "sequences").iterdir())[0]
    frames = sk.folder_frames(clean_tree / "sequences" / seq)
    for condition in CONDITIONS:
        target = one / condition / "sequences" / seq
        for camera in sk.CAMERAS:
            assert sk.folder_frames(target, camera) == frames, (condition, camera)
        assert (target / "calib.txt").read_bytes() == (clean_tree / "sequences" / seq / "calib.txt").read_bytes()
        assert (target / "poses.txt").is_file() and (target / "voxels").resolve() == (clean_tree / "sequences" / seq / "voxels").resolve()
        doc = json.loads((one / condition / "records.json").read_text())
        assert doc["condition"] == condition and doc["backend"] == "opencv" and len(doc["images"][seq]["image_3"]) == len(frames)
        dataset, _ = open_split(one / condition, "val", window=2, image_size=(80, 24), grid_downsample=1)
        assert len(dataset) == len(sk.list_labelled_frames(clean_tree, seq)) and dataset[0].images.shape[0] == 3
    if (clean_tree / "sequences" / seq / "times.txt").is_file():
        assert (one / "fog-strong" / "sequences" / seq / "times.txt").is_file()
    depth = json.loads((one / "fog-strong" / "records.json").read_text())["depth"][seq]
    kinds = {source["source"] for source in depth.values()}
    assert kinds == ({"rendered"} if (clean_tree / "sequences" / seq / "depth_2").is_dir() else {"stereo"})


def test_replay_rebuilds_byte_for_byte_and_verify_checks(clean_tree: Path, tmp_path: Path) -> None:
    out = tmp_path / "c"
    assert run(*tree_args(clean_tree, out)).exit_code == 0
    rebuilt = tmp_path / "again"
    replay = run_plain("replay", str(out / "fog-strong" / "records.json"), "--root", str(clean_tree), "--out", str(rebuilt))
    assert replay.exit_code == 0, replay.output
    assert hashes(rebuilt) == hashes(out / "fog-strong")
    for folder in (out / "fog-strong", rebuilt):
        ok = run_plain("verify", str(folder), "--root", str(clean_tree))
        assert ok.exit_code == 0 and "verified" in ok.output, ok.output
    seq = sorted(p.name for p in (clean_tree / "sequences").iterdir())[0]
    altered = rebuilt / "sequences" / seq / "image_3" / "000002.png"
    image = sk.read_image(altered)
    image[0, 0] ^= 1
    sk.write_image(altered, image)
    line = error_line(run_plain("verify", str(rebuilt), "--root", str(clean_tree)))
    assert str(altered) in line and "sha256" in line


def test_verify_fails_on_a_condition_whose_images_are_the_clean_ones(tmp_path: Path) -> None:
    root = tmp_path / "kitti"
    write_tree(root, frames=4)
    sets = ["--set", "corruptions.fog.strong.beta_per_m=0.0", "--set", "corruptions.fog.strong.sensor_noise=false"]
    assert run("tree", str(root), str(tmp_path / "c"), "--condition", "fog-strong", "--sequences", "08", *sets).exit_code == 0
    line = error_line(run_plain("verify", str(tmp_path / "c" / "fog-strong"), "--root", str(root)))
    assert "equals the clean one" in line


def test_a_swapped_in_clean_tree_fails_verify(tmp_path: Path) -> None:
    root = tmp_path / "kitti"
    write_tree(root, frames=4)
    out = tmp_path / "c"
    assert run("tree", str(root), str(out), "--condition", "rain-strong", "--sequences", "08").exit_code == 0
    for camera in sk.CAMERAS:  # what a failed symlink swap leaves: the clean frames under the corrupted name
        shutil.rmtree(out / "rain-strong" / "sequences" / "08" / camera)
        (out / "rain-strong" / "sequences" / "08" / camera).symlink_to(root / "sequences" / "08" / camera)
    assert "equals the clean one" in error_line(run_plain("verify", str(out / "rain-strong"), "--root", str(root)))


def test_bad_inputs_are_one_line_and_write_nothing(tmp_path: Path) -> None:
    root = tmp_path / "kitti"
    write_tree(root, frames=3)
    before = hashes(root)
    assert "not a SemanticKITTI tree" in error_line(run("tree", str(tmp_path / "nothing"), str(tmp_path / "o")))
    assert "inside the input" in error_line(run("tree", str(root), str(root / "c"), "--sequences", "08"))
    assert "hail-strong" in error_line(run("tree", str(root), str(tmp_path / "o"), "--condition", "hail-strong"))
    assert "sequence 09 not found" in error_line(run("tree", str(root), str(tmp_path / "o"), "--sequences", "09"))
    mono = tmp_path / "mono"
    write_tree(mono, right=False, frames=3)
    line = error_line(run("tree", str(mono), str(tmp_path / "m"), "--condition", "sunlight-strong", "--sequences", "08"))
    assert "image_3" in line and "--cameras 2" in line
    ok = run("tree", str(mono), str(tmp_path / "m"), "--condition", "sunlight-strong", "--sequences", "08", "--cameras", "2")
    assert ok.exit_code == 0, ok.output
    assert not (tmp_path / "m" / "sunlight-strong" / "sequences" / "08" / "image_3").exists()
    assert hashes(root) == before and not (tmp_path / "o").exists() and not (root / "c").exists()
    other = tmp_path / "other"  # another clean tree than the records were made from
    shutil.copytree(mono, other)
    image = sk.read_image(other / "sequences" / "08" / "image_2" / "000001.png")
    sk.write_image(other / "sequences" / "08" / "image_2" / "000001.png", 255 - image)
    records = tmp_path / "m" / "sunlight-strong" / "records.json"
    assert "clean tree" in error_line(run_plain("replay", str(records), "--root", str(other), "--out", str(tmp_path / "r")))
    assert not (tmp_path / "r").exists()


def test_a_killed_run_leaves_no_tree_that_verify_passes(tmp_path: Path) -> None:
    root = tmp_path / "kitti"
    write_tree(root, frames=6)
    out = tmp_path / "c"
    code = (
        "import os, sys\n"
        "import reliocc.conditions.tree as t\n"
        "written = []\n"
        "original = t.write_image\n"
        "def write(path, image):\n"
        "    written.append(path)\n"
        "    if len(written) == 4: os.kill(os.getpid(), 9)\n"
        "    original(path, image)\n"
        "t.write_image = write\n"
        "from pipeline.cli import app\n"
        f"sys.argv = ['reliocc', 'corrupt', 'tree', {str(root)!r}, {str(out)!r}, '--condition', 'fog-strong', "
        f"'--sequences', '08', '--params', {str(PARAMS_FILE)!r}]\n"
        "app()\n"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == -9, done.stderr
    assert not (out / "fog-strong").exists()  # only the temporary folder, which no reader takes for a tree
    line = error_line(run_plain("verify", str(out / "fog-strong"), "--root", str(root)))
    assert "records" in line


def test_the_condition_stage_writes_through_the_tree_writer(tmp_path: Path) -> None:
    root = tmp_path / "world"
    write_tree(root, frames=7)
    write_manifest(root, MANIFEST)
    result = run("dataset", "--condition", "rain-strong", "--data", str(root), "--out", str(tmp_path / "cond"))
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "cond" / "records.json").read_text())
    assert doc["tree"]["format"] == tree_module.TREE_FORMAT and doc["tree"]["labels"] == "none"
    assert not (tmp_path / "cond" / "sequences" / "08" / "voxels").exists()  # labels stay in the dataset
    assert (tmp_path / "cond" / "sequences" / "08" / "stereo_2").is_dir()
    ok = run_plain("verify", str(tmp_path / "cond"), "--root", str(root))
    assert ok.exit_code == 0, ok.output


def test_apply_takes_the_backend_option(tmp_path: Path) -> None:
    pytest.importorskip("kornia")
    from tests.corruptions.scene import stereo_street

    frames, _, _ = stereo_street(1, 48, 160)["image_2"]
    image = tmp_path / "x.png"
    sk.write_image(image, frames[0])
    outs = {}
    for backend in ("opencv", "kornia"):
        result = run(str(image), str(tmp_path / f"{backend}.png"), "-c", "sunlight-strong", "--backend", backend)
        assert result.exit_code == 0 and f"({backend};" in result.output, result.output
        assert json.loads((tmp_path / f"{backend}.json").read_text())["backend"] == backend
        outs[backend] = sk.read_image(tmp_path / f"{backend}.png").astype(int)
    assert np.abs(outs["opencv"] - outs["kornia"]).max() <= 2
    assert "backend" in error_line(run(str(image), str(tmp_path / "b.png"), "-c", "sunlight-strong", "--backend", "cuda"))


def test_a_kornia_tree_is_verified_within_the_parity_tolerance(tmp_path: Path) -> None:
    """kornia is not byte-exact across instruction sets: its trees are compared within 2 grey levels."""
    pytest.importorskip("kornia")
    root = tmp_path / "kitti"
    write_tree(root, frames=3)
    out = tmp_path / "c"
    made = run("tree", str(root), str(out), "--condition", "fog-strong", "--sequences", "08", "--backend", "kornia")
    assert made.exit_code == 0, made.output
    image_path = out / "fog-strong" / "sequences" / "08" / "image_2" / "000001.png"
    image = sk.read_image(image_path)
    image[0, 0] = np.clip(image[0, 0].astype(int) + 1, 0, 255).astype(np.uint8)  # what another CPU might give
    sk.write_image(image_path, image)
    ok = run_plain("verify", str(out / "fog-strong"), "--root", str(root))
    assert ok.exit_code == 0 and "within 2 grey levels" in ok.output and "1 image(s) differ" in ok.output, ok.output
    image[0, 0] = np.clip(image[0, 0].astype(int) + 40, 0, 255).astype(np.uint8)
    sk.write_image(image_path, image)
    assert "grey levels (kornia tolerance 2)" in error_line(run_plain("verify", str(out / "fog-strong"), "--root", str(root)))
