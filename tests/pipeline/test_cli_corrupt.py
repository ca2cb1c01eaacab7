"""``reliocc corrupt``: apply (the default command), preview, list and dataset, through CliRunner."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import corruptions
from reliocc.conditions import frames as corrupt_io
from reliocc.conditions.sources import discover
from pipeline.cli import app
from reliocc.data import semantickitti as sk
from reliocc.data.manifest import write_manifest
from tests.corruptions.conftest import CONDITIONS, PARAMS, corrupt
from tests.corruptions.scene import STEREO_BASELINE_M, stereo_street, street_sequence

ROOT = Path(__file__).resolve().parents[2]
PARAMS_FILE = ROOT / "configs" / "tiny.yaml"
H, W = 48, 160


def run(*args: str):
    result = CliRunner().invoke(app, ["corrupt", *args, "--params", str(PARAMS_FILE)] if args[0] != "--help" else ["corrupt", *args])
    return result


def error_line(result) -> str:
    assert result.exit_code == 1, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    return lines[0]


def calib_with(k: np.ndarray) -> sk.Calib:
    """Camera 2 at the origin with intrinsics ``k``; camera 3 ``STEREO_BASELINE_M`` to its right (rectified)."""
    p2 = np.zeros((3, 4))
    p2[:, :3] = k
    p3 = p2.copy()
    p3[0, 3] = -k[0, 0] * STEREO_BASELINE_M
    eye = np.hstack([np.eye(3), np.zeros((3, 1))])
    return sk.Calib(P0=eye, P1=eye, P2=p2, P3=p3, Tr=np.eye(4))


@pytest.fixture()
def sequence_tree(tmp_path: Path) -> tuple[Path, np.ndarray, np.ndarray, np.ndarray]:
    """``tmp/tree/sequences/08``: 7 stereo frames (image_2/3, depth_2/3), calib.txt, labels at frames 0 and 5."""
    rig = stereo_street(7, H, W)
    frames, depth, k = rig["image_2"]
    seq = tmp_path / "tree" / "sequences" / "08"
    for camera, (images, depths, _) in rig.items():
        for i, (image, d) in enumerate(zip(images, depths)):
            sk.write_image(sk.image_path(seq.parent.parent, "08", i, camera), image)
            sk.write_depth(sk.depth_path(seq.parent.parent, "08", i, camera), d)
    (seq / "voxels").mkdir()
    for i in (0, 5):
        (seq / "voxels" / f"{i:06d}.label").write_bytes(b"")
    sk.write_calib(seq / "calib.txt", calib_with(k))
    sk.write_poses(seq / "poses.txt", np.repeat(np.eye(4)[None], 7, axis=0))
    stored = np.stack([sk.read_depth(seq / "depth_2" / f"{i:06d}.png") for i in range(7)])
    return seq, frames, stored, k


def test_list_prints_every_condition() -> None:
    result = run("list", "--json")
    assert result.exit_code == 0, result.output
    listing = json.loads(result.output)
    assert list(listing["conditions"]) == CONDITIONS
    assert listing["conditions"]["fog-strong"]["parameters"]["beta_per_m"] == PARAMS.fog["strong"].beta_per_m
    table = run("list")
    assert table.exit_code == 0 and all(c in table.output for c in CONDITIONS)


def test_apply_one_image_is_the_default_command_and_replays(tmp_path: Path) -> None:
    frames, _, _ = street_sequence(1, H, W)
    image = tmp_path / "in" / "000012.png"
    sk.write_image(image, frames[0])
    default = run(str(image), str(tmp_path / "a.png"), "--corruption", "rain", "--severity", "strong", "--seed", "3",
                  "--flat-road-depth")
    explicit = run("apply", str(image), str(tmp_path / "b.png"), "-c", "rain-strong", "--seed", "3", "--flat-road-depth")
    assert default.exit_code == 0 and explicit.exit_code == 0, default.output + explicit.output
    assert "depth: flat_road" in default.output and "opencv" in default.output
    out = sk.read_image(tmp_path / "a.png")
    assert np.array_equal(out, sk.read_image(tmp_path / "b.png")) and not np.array_equal(out, frames[0])
    document = json.loads((tmp_path / "a.json").read_text())
    assert document["depth"] == {"in": {"image_2": {"source": "flat_road"}}} and document["backend"] == "opencv"
    record = corruptions.records_from_document(document)["in"]
    assert record.frames == (12,) and record.seed == 3
    assert np.array_equal(corruptions.apply(frames, record), out[None])


def test_apply_folder_with_depth_folder(tmp_path: Path) -> None:
    frames, depth, _ = street_sequence(3, H, W)
    for i in range(3):
        sk.write_image(tmp_path / "frames" / f"f{i}.png", frames[i])
        (tmp_path / "depth").mkdir(exist_ok=True)
        np.save(tmp_path / "depth" / f"f{i}.npy", depth[i])
    result = run(str(tmp_path / "frames"), str(tmp_path / "out"), "-c", "fog", "-s", "strong", "--depth", str(tmp_path / "depth"))
    assert result.exit_code == 0, result.output
    expected, _ = corrupt("fog-strong", frames, sequence="frames", depth=depth)
    for i in range(3):
        assert np.array_equal(sk.read_image(tmp_path / "out" / f"f{i}.png"), expected[i])
    assert "frames" in json.loads((tmp_path / "out" / "records.json").read_text())["sequences"]


@pytest.mark.parametrize("condition", CONDITIONS)
def test_apply_sequence_uses_depth_and_calibration(condition, sequence_tree, tmp_path: Path, monkeypatch) -> None:
    seq, frames, depth, k = sequence_tree
    monkeypatch.setattr(corrupt_io, "CHUNK_FRAMES", 3)  # chunks must not change any frame
    name, severity = corruptions.parse_condition(condition)
    args = [str(seq), str(tmp_path / "out"), "-c", name] + ([] if name == "clean" else ["-s", severity])
    result = run(*args)
    assert result.exit_code == 0, result.output
    expected, _ = corrupt(condition, frames, depth=depth, intrinsics=k)
    for i in range(7):
        assert np.array_equal(sk.read_image(tmp_path / "out" / "image_2" / f"{i:06d}.png"), expected[i]), i
    doc = json.loads((tmp_path / "out" / "records.json").read_text())
    assert doc["condition"] == condition
    assert corruptions.records_from_document(doc)["08"].frames == tuple(range(7))


def test_stale_frames_across_chunks_match_the_whole_sequence(sequence_tree, tmp_path: Path, monkeypatch) -> None:
    seq, frames, depth, k = sequence_tree
    monkeypatch.setattr(corrupt_io, "CHUNK_FRAMES", 2)
    table = corruptions.FrameDropSeverity(probability=0.5, mode="stale")
    source = discover(seq, depth=None, sequence=None)
    written: dict[int, np.ndarray] = {}
    record = corrupt_io.corrupt_frames(source, range(7), "frame_drop", "half", table, 0, write=written.__setitem__)
    expected, whole = corruptions.corrupt(frames, "frame_drop", "half", table, seed=0, sequence="08")
    assert record == whole and any(whole.dropped())
    assert all(np.array_equal(written[i], expected[i]) for i in range(7))


def test_preview_writes_a_grid_of_every_condition(sequence_tree, tmp_path: Path) -> None:
    seq, _, _, _ = sequence_tree
    result = run("preview", str(seq), str(tmp_path / "preview.png"), "--frames", "2")
    assert result.exit_code == 0, result.output
    grid = sk.read_image(tmp_path / "preview.png")
    from corruptions.preview import GAP_PX, LABEL_BAR_PX

    n = len(CONDITIONS)  # clean and every level of the params file
    assert grid.shape[0] == n * (H + LABEL_BAR_PX) + (n - 1) * GAP_PX
    assert grid.shape[1] == 2 * W + GAP_PX
    narrow = run("preview", str(seq), str(tmp_path / "narrow.png"), "--frames", "2", "--panel-width", str(W // 2))
    assert narrow.exit_code == 0, narrow.output
    assert sk.read_image(tmp_path / "narrow.png").shape[1] == 2 * (W // 2) + GAP_PX


def test_dataset_corrupts_both_cameras_of_the_frames_samples_read_and_their_stereo(sequence_tree, tmp_path: Path) -> None:
    seq, frames, depth, k = sequence_tree
    write_manifest(seq.parent.parent, {"format": "semantickitti", "kind": "synthetic", "splits": {"val": {"sequences": ["08"]}},
                                       "grid": {"shape": [8, 8, 8], "voxel_size": 6.4, "origin": [0.0, -25.6, -2.0]}})
    out, diagnostics = tmp_path / "corrupted", tmp_path / "stereo.json"
    result = run("dataset", "--condition", "fog-strong", "--data", str(tmp_path / "tree"), "--out", str(out),
                 "--diagnostics", str(diagnostics))
    assert result.exit_code == 0, result.output
    window = PARAMS_window()
    wanted = sorted({max(0, f - j) for f in (0, 5) for j in range(window + 1)})
    for folder in ("image_2", "image_3", "stereo_2"):
        assert sorted(int(p.stem) for p in (out / "sequences" / "08" / folder).glob("*.png")) == wanted, folder
    rig = corruptions.rig_records_from_document(json.loads((out / "records.json").read_text()))["08"]
    assert set(rig) == {"image_2", "image_3"} and rig["image_2"].sequence_params == rig["image_3"].sequence_params
    for camera in ("image_2", "image_3"):
        for f in wanted:
            image = sk.read_image(sk.image_path(out, "08", f, camera))
            clean = sk.read_image(sk.image_path(seq.parent.parent, "08", f, camera))
            camera_depth = sk.read_depth(sk.depth_path(seq.parent.parent, "08", f, camera))
            replay = corruptions.apply(clean[None], rig[camera].subset([f]), depth=camera_depth[None], intrinsics=k)
            assert np.array_equal(replay[0], image), (camera, f)
    stereo = sk.read_depth(sk.stereo_path(out, "08", wanted[-1]))
    assert stereo.shape == (H, W) and np.isfinite(stereo).mean() > 0.3  # the pair still matches under fog
    report = json.loads(diagnostics.read_text())
    assert report["condition"] == "fog-strong" and report["reference"] == "rendered depth"
    assert report["frames"] == len(wanted) and 0 < report["total"]["coverage"] <= 1
    clean_out = tmp_path / "clean"
    assert run("dataset", "--condition", "clean", "--data", str(tmp_path / "tree"), "--out", str(clean_out)).exit_code == 0
    for f in wanted:
        for camera in ("image_2", "image_3"):
            name = f"sequences/08/{camera}/{f:06d}.png"
            assert (clean_out / name).read_bytes() == (seq.parent.parent / name).read_bytes()


def test_dataset_without_the_right_camera_is_one_line(sequence_tree, tmp_path: Path) -> None:
    seq, _, _, _ = sequence_tree
    write_manifest(seq.parent.parent, {"format": "semantickitti", "kind": "synthetic", "splits": {"val": {"sequences": ["08"]}},
                                       "grid": {"shape": [8, 8, 8], "voxel_size": 6.4, "origin": [0.0, -25.6, -2.0]}})
    (seq / "image_3" / "000003.png").unlink()
    result = run("dataset", "--condition", "fog-strong", "--data", str(tmp_path / "tree"), "--out", str(tmp_path / "x"))
    assert result.exit_code == 1 and "image_3" in result.output and result.output.count("\n") == 1
    assert not (tmp_path / "x").exists()


def PARAMS_window() -> int:
    import yaml

    return int(yaml.safe_load(PARAMS_FILE.read_text())["data"]["window"])


# ----------------------------------------------------------------------------- errors


def test_unknown_corruption_and_severity(tmp_path: Path) -> None:
    frames, _, _ = street_sequence(1, H, W)
    sk.write_image(tmp_path / "x.png", frames[0])
    assert "hail" in error_line(run(str(tmp_path / "x.png"), str(tmp_path / "o.png"), "-c", "hail", "-s", "weak"))
    assert "stong" in error_line(run(str(tmp_path / "x.png"), str(tmp_path / "o.png"), "-c", "fog", "-s", "stong"))
    assert "--severity" in error_line(run(str(tmp_path / "x.png"), str(tmp_path / "o.png"), "-c", "fog"))
    assert "hail-weak" in error_line(run("dataset", "--condition", "hail-weak", "--data", str(tmp_path), "--out", str(tmp_path / "d")))
    assert "manifest" in error_line(run("dataset", "--condition", "fog-weak", "--data", str(tmp_path), "--out", str(tmp_path / "d")))
    assert not (tmp_path / "o.png").exists()


def test_unreadable_image_and_bad_depth_write_nothing(tmp_path: Path) -> None:
    frames, depth, _ = street_sequence(2, H, W)
    folder = tmp_path / "frames"
    sk.write_image(folder / "000000.png", frames[0])
    (folder / "000001.png").write_bytes(b"not a png")
    line = error_line(run(str(folder), str(tmp_path / "out"), "-c", "fog", "-s", "weak", "--flat-road-depth"))
    assert "000001.png" in line
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out*"))
    sk.write_image(folder / "000001.png", frames[1])
    (tmp_path / "depth").mkdir()
    for i in range(2):
        np.save(tmp_path / "depth" / f"{i:06d}.npy", depth[i][:, :-1])
    line = error_line(run(str(folder), str(tmp_path / "out"), "-c", "fog", "-s", "weak", "--depth", str(tmp_path / "depth")))
    assert "000000.npy" in line and "expected" in line
    assert not (tmp_path / "out").exists()


def test_bad_inputs_and_outputs(tmp_path: Path) -> None:
    frames, _, _ = street_sequence(1, H, W)
    sk.write_image(tmp_path / "x.png", frames[0])
    assert "no such" in error_line(run(str(tmp_path / "missing.png"), str(tmp_path / "o.png"), "-c", "fog", "-s", "weak"))
    assert ".png" in error_line(run(str(tmp_path / "x.png"), str(tmp_path / "o.jpg"), "-c", "fog", "-s", "weak"))
    (tmp_path / "empty").mkdir()
    assert "no images" in error_line(run(str(tmp_path / "empty"), str(tmp_path / "o"), "-c", "fog", "-s", "weak"))
    grey = tmp_path / "grey.png"
    import cv2

    cv2.imwrite(str(grey), np.zeros((8, 8), np.uint8))
    assert "RGB" in error_line(run(str(grey), str(tmp_path / "g.png"), "-c", "sunlight", "-s", "weak"))
    assert "depth" in error_line(run(str(tmp_path / "x.png"), str(tmp_path / "o.png"), "-c", "fog", "-s", "weak", "--depth", str(tmp_path)))


def test_dataset_on_a_generated_tree(tmp_path: Path) -> None:
    """End to end on a tree of the project's generator: real manifest, calib, depth_2 and labels."""
    from tests.corruptions.scene import synthetic_frames, synthetic_tree

    tree = synthetic_tree()
    frames, depth, k = synthetic_frames()
    out = tmp_path / "rain-strong"
    result = run("dataset", "--condition", "rain-strong", "--data", str(tree), "--out", str(out))
    assert result.exit_code == 0, result.output
    records = corruptions.records_from_document(json.loads((out / "records.json").read_text()))
    wanted = list(records["00"].frames)
    assert wanted == sorted({max(0, f - j) for f in sk.list_labelled_frames(tree, "00") for j in range(PARAMS_window() + 1)})
    expected, _ = corrupt("rain-strong", frames[wanted], frame_indices=wanted, sequence="00", depth=depth[wanted], intrinsics=k)
    for i, f in enumerate(wanted):
        assert np.array_equal(sk.read_image(out / "sequences" / "00" / "image_2" / f"{f:06d}.png"), expected[i])


def test_one_frame_of_a_sequence_matches_the_whole_sequence(sequence_tree, tmp_path: Path) -> None:
    """An image inside sequences/08/image_2 keys on sequence 08 and uses its depth_2 and calib."""
    seq, frames, depth, k = sequence_tree
    result = run(str(seq / "image_2" / "000003.png"), str(tmp_path / "one.png"), "-c", "rain", "-s", "weak")
    assert result.exit_code == 0, result.output
    expected, _ = corrupt("rain-weak", frames, depth=depth, intrinsics=k)
    assert np.array_equal(sk.read_image(tmp_path / "one.png"), expected[3])
    result = run(str(seq / "image_2"), str(tmp_path / "all"), "-c", "rain", "-s", "weak")
    assert result.exit_code == 0, result.output
    assert np.array_equal(sk.read_image(tmp_path / "all" / "image_2" / "000003.png"), expected[3])


def test_preview_of_a_dataset_folder_shows_its_first_val_sequence(tmp_path: Path) -> None:
    """As the report stage calls it: `reliocc corrupt preview data/dataset OUT.png`."""
    from tests.corruptions.scene import synthetic_tree

    result = run("preview", str(synthetic_tree()), str(tmp_path / "p.png"), "--frames", "1")
    assert result.exit_code == 0, result.output
    grid = sk.read_image(tmp_path / "p.png")
    assert grid.shape[1] == 610 and f"{len(CONDITIONS)} conditions" in result.output


def test_stale_frame_whose_source_is_missing_is_an_error(tmp_path: Path) -> None:
    frames, _, _ = street_sequence(1, H, W)
    sk.write_image(tmp_path / "000020.png", frames[0])
    table = corruptions.FrameDropSeverity(probability=0.5, mode="stale")
    sequence = next(
        s for s in (f"s{i}" for i in range(100))
        if corruptions.sample("frame_drop", "strong", table, seed=0, sequence=s, frames=[20]).frame_params[0].source is not None
    )
    sets = ["--set", "corruptions.frame_drop.strong.mode=stale", "--set", "corruptions.frame_drop.strong.probability=0.5"]
    line = error_line(run(str(tmp_path / "000020.png"), str(tmp_path / "o.png"), "-c", "frame_drop", "-s", "strong",
                          "--sequence", sequence, *sets))
    assert "repeats frame" in line and not (tmp_path / "o.png").exists()
