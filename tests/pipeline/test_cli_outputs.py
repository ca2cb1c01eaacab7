"""Outputs never replace inputs or folders reliocc did not write, a sequence folder is read where it is,
depth-aware corruptions say where their depth came from, and unwritable outputs are refused before any work.

Every refusal is checked the same way: exit code 1 with one ``error:`` line, the input tree's bytes
unchanged (hashes before and after), and the output absent (or, for a folder that was there, unchanged).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import corruptions
from pipeline.cli import app
from reliocc.data import semantickitti as sk
from reliocc.data.manifest import write_manifest
from reliocc.outputs import OWNER_MARKER
from tests.corruptions.scene import stereo_street
from tests.pipeline.test_cli_corrupt import PARAMS_FILE, calib_with, error_line

H, W = 48, 160
MANIFEST = {"format": "semantickitti", "kind": "synthetic", "splits": {"val": {"sequences": ["08"]}},
            "grid": {"shape": [8, 8, 8], "voxel_size": 6.4, "origin": [0.0, -25.6, -2.0]}}


def run(*args: str):
    return CliRunner().invoke(app, [*args, "--params", str(PARAMS_FILE)])


def hashes(folder: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file under ``folder`` (the state a refusal must not change)."""
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def write_tree(root: Path, *, depth: bool = True, right: bool = True, frames: int = 7, labels: tuple[int, ...] = ()) -> Path:
    """``root/sequences/08``: a stereo street (image_2, image_3, depth_2/3 when ``depth``), calib, poses, and
    voxel labels at frames 0 and 5: empty placeholder files, or real ones at SemanticKITTI's grid ``labels``."""
    rig = stereo_street(frames, H, W)
    _, _, k = rig["image_2"]
    seq = root / "sequences" / "08"
    for camera, (images, depths, _) in rig.items():
        if camera == "image_3" and not right:
            continue
        for i, (image, d) in enumerate(zip(images, depths)):
            sk.write_image(sk.image_path(root, "08", i, camera), image)
            if depth:
                sk.write_depth(sk.depth_path(root, "08", i, camera), d)
    (seq / "voxels").mkdir(parents=True)
    for i in (0, 5):
        if labels:
            raw = np.zeros(labels, np.uint16)
            raw[: labels[0] // 2, :, 0] = 40  # road ahead
            sk.write_voxels(seq / "voxels" / f"{i:06d}", raw, np.zeros(labels, bool), occupancy=raw > 0)
        else:
            (seq / "voxels" / f"{i:06d}.label").write_bytes(b"")
    sk.write_calib(seq / "calib.txt", calib_with(k))
    sk.write_poses(seq / "poses.txt", np.repeat(np.eye(4)[None], frames, axis=0))
    return seq


@pytest.fixture()
def world(tmp_path: Path) -> Path:
    """A dataset folder laid out like ``data/dataset``: the tree and its manifest."""
    root = tmp_path / "world"
    write_tree(root)
    write_manifest(root, MANIFEST)
    return root


def refused(result, *, unchanged: dict[Path, dict[str, str]], absent: tuple[Path, ...] = (), says: str = "") -> str:
    line = error_line(result)
    assert says in line, line
    for folder, before in unchanged.items():
        assert hashes(folder) == before, f"{folder} changed"
    for path in absent:
        assert not os.path.lexists(path), path
    return line


# ----------------------------------------------------------------------------- 1. outputs that are inputs


def test_dataset_out_is_the_dataset(world: Path) -> None:
    before = hashes(world)
    refused(run("corrupt", "dataset", "--condition", "fog-strong", "--data", str(world), "--out", str(world)),
            unchanged={world: before}, says="is the input")


def test_dataset_out_inside_the_dataset(world: Path) -> None:
    before = hashes(world)
    refused(run("corrupt", "dataset", "--condition", "clean", "--data", str(world), "--out", str(world / "sequences" / "08")),
            unchanged={world: before}, says="inside the input")


def test_dataset_out_is_the_real_tree_a_manifest_points_at(tmp_path: Path) -> None:
    real = tmp_path / "kitti"
    write_tree(real, depth=False)
    ds = tmp_path / "ds"
    write_manifest(ds, {**MANIFEST, "kind": "real", "root": str(real)})
    before = hashes(real)
    refused(run("corrupt", "dataset", "--condition", "fog-strong", "--data", str(ds), "--out", str(real)),
            unchanged={real: before, ds: hashes(ds)}, says="is the input")
    refused(run("corrupt", "dataset", "--condition", "fog-strong", "--data", str(ds), "--out", str(tmp_path)),
            unchanged={real: before}, says="contains the input")


def test_folder_out_is_the_input_folder(tmp_path: Path) -> None:
    frames, _, _ = stereo_street(2, H, W)["image_2"]
    imgs = tmp_path / "imgs"
    for i, image in enumerate(frames):
        sk.write_image(imgs / f"{i:06d}.png", image)
    before = hashes(imgs)
    refused(run("corrupt", str(imgs), str(imgs), "-c", "sunlight", "-s", "strong"), unchanged={imgs: before}, says="is the input")
    refused(run("corrupt", str(imgs), str(imgs / "out"), "-c", "sunlight", "-s", "strong"), unchanged={imgs: before},
            absent=(imgs / "out",), says="inside the input")
    link = tmp_path / "link"
    link.symlink_to(imgs)
    refused(run("corrupt", str(imgs), str(link), "-c", "sunlight", "-s", "strong"), unchanged={imgs: before}, says="is the input")


def test_image_out_is_the_input_image(tmp_path: Path) -> None:
    frames, _, _ = stereo_street(1, H, W)["image_2"]
    image = tmp_path / "x.png"
    sk.write_image(image, frames[0])
    before = hashes(tmp_path)
    refused(run("corrupt", str(image), str(image), "-c", "sunlight", "-s", "weak"), unchanged={tmp_path: before},
            says="is the input")


def test_a_folder_reliocc_did_not_write_is_never_replaced(world: Path, tmp_path: Path) -> None:
    mine = tmp_path / "thesis"
    mine.mkdir()
    (mine / "chapter1.tex").write_text("years of work")
    before = hashes(mine)
    refused(run("corrupt", "dataset", "--condition", "clean", "--data", str(world), "--out", str(mine)),
            unchanged={mine: before, world: hashes(world)}, says="did not write")
    refused(run("stereo", "dataset", "--data", str(world), "--out", str(mine)), unchanged={mine: before}, says="did not write")
    refused(run("data", "generate", "--out", str(mine)), unchanged={mine: before}, says="did not write")
    seq = world / "sequences" / "08"
    refused(run("corrupt", str(seq), str(mine), "-c", "clean"), unchanged={mine: before}, says="did not write")
    forced = run("corrupt", str(seq), str(mine), "-c", "clean", "--force")  # explicit: replaced
    assert forced.exit_code == 0, forced.output
    assert (mine / OWNER_MARKER).is_file() and not (mine / "chapter1.tex").exists()
    again = run("corrupt", str(seq), str(mine), "-c", "sunlight", "-s", "weak")  # reliocc's own output: replaced
    assert again.exit_code == 0, again.output
    assert json.loads((mine / "records.json").read_text())["condition"] == "sunlight-weak"


def test_an_empty_folder_may_be_written(world: Path, tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    result = run("corrupt", str(world / "sequences" / "08"), str(empty), "-c", "clean")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (empty / "image_2").iterdir())[0] == "000000.png"


# ----------------------------------------------------------------------------- 2. the folder given is the folder read


def test_a_sequence_folder_is_read_where_it_lies(tmp_path: Path, monkeypatch) -> None:
    write_tree(tmp_path, frames=7)  # tmp/sequences/08: 7 frames, what ``given.parent.parent/sequences/08`` names
    given = tmp_path / "other" / "08"  # the folder the user names, outside any sequences/ folder: 3 frames
    shutil.copytree(write_tree(tmp_path / "elsewhere", frames=3), given)
    monkeypatch.chdir(tmp_path)
    result = run("corrupt", str(given), str(tmp_path / "out"), "-c", "clean")
    assert result.exit_code == 0, result.output
    assert "3 frame(s)" in result.output
    for camera in ("image_2", "image_3"):
        written = sorted((tmp_path / "out" / camera).iterdir())
        assert [p.name for p in written] == [f"{i:06d}.png" for i in range(3)]
        assert all(p.read_bytes() == (given / camera / p.name).read_bytes() for p in written)
    doc = json.loads((tmp_path / "out" / "records.json").read_text())
    assert list(doc["sequences"]) == ["08"]
    relative = run("corrupt", "sequences/08", str(tmp_path / "rel"), "-c", "clean")  # relative to the working folder
    assert relative.exit_code == 0 and "7 frame(s)" in relative.output, relative.output


def test_stereo_of_a_sequence_folder_outside_sequences(tmp_path: Path) -> None:
    seq = write_tree(tmp_path / "t", frames=2)
    given = tmp_path / "loose"
    shutil.copytree(seq, given)
    result = run("stereo", str(given), str(tmp_path / "depth"))
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "depth" / "stereo_2").iterdir()) == ["000000.png", "000001.png"]


# ----------------------------------------------------------------------------- 4. where the depth comes from


def test_fog_on_a_real_tree_uses_the_clean_pairs_stereo_depth(tmp_path: Path) -> None:
    seq = write_tree(tmp_path / "kitti", depth=False, frames=3)
    result = run("corrupt", str(seq), str(tmp_path / "out"), "-c", "fog", "-s", "strong")
    assert result.exit_code == 0, result.output
    assert "image_2 stereo, image_3 stereo" in result.output
    doc = json.loads((tmp_path / "out" / "records.json").read_text())
    for camera, view in (("image_2", "left"), ("image_3", "right (mirrored pair)")):
        source = doc["depth"]["08"][camera]
        assert source["source"] == "stereo" and source["view"] == view and source["settings"]["mode"]
    flat = run("corrupt", str(seq), str(tmp_path / "flat"), "-c", "fog", "-s", "strong", "--flat-road-depth")
    assert flat.exit_code == 0, flat.output  # a pair is there: stereo still wins over the flat road
    rig = stereo_street(3, H, W)
    near = rig["image_2"][1] < 8.0  # pixels of near surfaces: stereo keeps them visible, the flat road's 80 m sky would not
    fogged = sk.read_image(tmp_path / "out" / "image_2" / "000001.png").astype(float)
    clean = rig["image_2"][0][1].astype(float)
    assert np.abs(fogged - clean).mean(axis=2)[near[1]].mean() < np.abs(fogged - clean).mean(axis=2)[~near[1]].mean()


def test_depth_option_is_honoured_for_a_sequence(tmp_path: Path) -> None:
    with_depth = write_tree(tmp_path / "a", depth=True, frames=3)
    seq = write_tree(tmp_path / "b", depth=False, frames=3)
    given = tmp_path / "given-depth"
    for folder in ("depth_2", "depth_3"):
        shutil.copytree(with_depth / folder, given / folder)
    result = run("corrupt", str(seq), str(tmp_path / "out"), "-c", "rain", "-s", "strong", "--depth", str(given))
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "out" / "records.json").read_text())
    assert doc["depth"]["08"]["image_2"] == {"source": "given", "folder": str(given / "depth_2")}
    reference = run("corrupt", str(with_depth), str(tmp_path / "ref"), "-c", "rain", "-s", "strong")
    assert reference.exit_code == 0, reference.output
    for camera in ("image_2", "image_3"):
        for f in range(3):
            name = f"{camera}/{f:06d}.png"
            assert (tmp_path / "out" / name).read_bytes() == (tmp_path / "ref" / name).read_bytes(), name


def test_no_depth_and_no_pair_is_refused_with_how_to_give_depth(tmp_path: Path) -> None:
    seq = write_tree(tmp_path / "mono", depth=False, right=False, frames=3)
    before = hashes(seq)
    line = refused(run("corrupt", str(seq), str(tmp_path / "out"), "-c", "fog", "-s", "strong"),
                   unchanged={seq: before}, absent=(tmp_path / "out",), says="--depth")
    assert "--flat-road-depth" in line and "image_3" in line
    ok = run("corrupt", str(seq), str(tmp_path / "out"), "-c", "fog", "-s", "strong", "--flat-road-depth")
    assert ok.exit_code == 0, ok.output
    assert json.loads((tmp_path / "out" / "records.json").read_text())["depth"]["08"]["image_2"] == {"source": "flat_road"}
    frames = run("corrupt", str(seq), str(tmp_path / "drop"), "-c", "frame_drop", "-s", "strong")
    assert frames.exit_code == 0, frames.output  # needs no depth


def test_condition_records_say_rendered_depth(world: Path, tmp_path: Path) -> None:
    result = run("corrupt", "dataset", "--condition", "fog-strong", "--data", str(world), "--out", str(tmp_path / "c"))
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "c" / "records.json").read_text())
    assert doc["depth"]["08"]["image_3"] == {"source": "rendered", "folder": "depth_3"}
    assert doc["backend"] == "opencv"
    corruptions.rig_records_from_document(doc)  # still a valid records document


# ----------------------------------------------------------------------------- 5. unwritable outputs


@pytest.fixture()
def locked(tmp_path: Path):
    """A folder nothing can be created in (immutable for root, read-only otherwise)."""
    folder = tmp_path / "locked"
    folder.mkdir()
    if os.geteuid() == 0:
        if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(folder)]).returncode != 0:
            pytest.skip("running as root without chattr: no way to make an unwritable folder")
        yield folder
        subprocess.run(["chattr", "-i", str(folder)], check=True)
    else:
        folder.chmod(0o555)
        yield folder
        folder.chmod(0o755)


def test_unwritable_outputs_are_refused_before_any_work(world: Path, tmp_path: Path, locked: Path) -> None:
    seq = world / "sequences" / "08"
    image = seq / "image_2" / "000001.png"
    before = hashes(world)
    cases = [
        ("corrupt", str(image), str(locked / "one.png"), "-c", "sunlight", "-s", "weak"),
        ("corrupt", str(seq), str(locked / "seq"), "-c", "rain", "-s", "weak"),
        ("corrupt", "dataset", "--condition", "fog-strong", "--data", str(world), "--out", str(locked / "c")),
        ("corrupt", "preview", str(seq), str(locked / "p.png")),
        ("stereo", "dataset", "--data", str(world), "--out", str(locked / "s")),
    ]
    for args in cases:
        line = refused(run(*args), unchanged={world: before}, says="cannot be written")
        assert str(locked) in line
    assert list(locked.iterdir()) == []


def test_evaluate_predictions_refuses_an_unwritable_out_before_reading_predictions(world: Path, tmp_path: Path,
                                                                                   locked: Path) -> None:
    empty = tmp_path / "preds"
    empty.mkdir()
    refused(run("evaluate", "predictions", str(empty), "--data", str(world), "--out", str(locked / "m.json")),
            unchanged={world: hashes(world)}, says="cannot be written")
