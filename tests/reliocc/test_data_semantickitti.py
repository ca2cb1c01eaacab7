"""SemanticKITTI format: byte layout, round trips, learning_map, and every bad-input error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from reliocc.classes import IGNORE, LEARNING_MAP, RAW_ID, UNLABELED_RAW
from reliocc.data.grid import VoxelGrid
from reliocc.data.semantickitti import (
    Calib, check_stereo_sequence, depth_path, image_path, list_frames, list_labelled_frames, read_bits, read_calib,
    read_depth, read_image, read_image_size, read_poses, read_raw_labels, read_voxels, remap_labels, sequence_cameras,
    write_bits, write_calib, write_depth, write_image, write_poses, write_voxels,
)
from reliocc.data.synthetic.rig import kitti_calib
from reliocc.errors import ConfigError, DataFormatError, GridMismatchError

GRID = VoxelGrid(shape=(4, 6, 8), voxel_size=0.2)


def _calib() -> Calib:
    return kitti_calib(610, 185)


def test_bits_are_packed_msb_first_in_xyz_order(tmp_path: Path) -> None:
    mask = np.zeros(GRID.shape, dtype=bool)
    mask[0, 0, 0] = True  # flat index 0 -> bit 7 of byte 0
    mask[0, 0, 7] = True  # flat index 7 -> bit 0 of byte 0
    mask[0, 1, 1] = True  # flat index 9 -> bit 6 of byte 1 (z fastest, then y)
    mask[1, 0, 0] = True  # flat index 48 -> bit 7 of byte 6
    write_bits(tmp_path / "m.invalid", mask)
    data = (tmp_path / "m.invalid").read_bytes()
    expected = bytearray(GRID.num_voxels // 8)
    expected[0] = 0b1000_0001
    expected[1] = 0b0100_0000
    expected[6] = 0b1000_0000
    assert data == bytes(expected)
    np.testing.assert_array_equal(read_bits(tmp_path / "m.invalid", GRID), mask)


def test_labels_are_uint16_little_endian(tmp_path: Path) -> None:
    raw = np.zeros(GRID.shape, dtype=np.uint16)
    raw[0, 0, 1] = 0x0132  # not a real class; only the byte layout is checked here
    raw[3, 5, 7] = 40
    write_voxels(tmp_path / "000000", raw, np.zeros(GRID.shape, bool))
    data = (tmp_path / "000000.label").read_bytes()
    assert len(data) == 2 * GRID.num_voxels
    assert data[2:4] == b"\x32\x01" and data[-2:] == b"\x28\x00"
    np.testing.assert_array_equal(read_raw_labels(tmp_path / "000000.label", GRID), raw)


def test_voxel_round_trip_with_learning_map_and_ignore(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    raw_ids = np.array(sorted(LEARNING_MAP), dtype=np.uint16)
    raw = rng.choice(raw_ids, GRID.shape).astype(np.uint16)
    invalid = rng.random(GRID.shape) < 0.2
    occupancy = rng.random(GRID.shape) < 0.3
    write_voxels(tmp_path / "000005", raw, invalid, occupancy)
    labels = read_voxels(tmp_path / "000005", GRID)
    expected = np.empty(GRID.shape, dtype=np.uint8)
    for idx in np.ndindex(GRID.shape):  # naive reference of the documented rule
        r = int(raw[idx])
        train = LEARNING_MAP[r]
        if invalid[idx] or (train == 0 and r != UNLABELED_RAW):
            expected[idx] = IGNORE
        else:
            expected[idx] = train
    np.testing.assert_array_equal(labels, expected)
    np.testing.assert_array_equal(read_bits(tmp_path / "000005.bin", GRID), occupancy)
    assert labels.dtype == np.uint8


def test_remap_ignored_classes_and_moving_ids() -> None:
    raw = np.array([0, 1, 52, 99, 10, 252, 40, 60, 81], dtype=np.uint16)
    np.testing.assert_array_equal(remap_labels(raw), [0, IGNORE, IGNORE, IGNORE, 1, 1, 9, 9, 19])


def test_unknown_raw_id_is_an_error_naming_file_and_id(tmp_path: Path) -> None:
    raw = np.full(GRID.shape, RAW_ID["road"], dtype=np.uint16)
    raw[1, 2, 3] = 77
    write_voxels(tmp_path / "000000", raw, np.zeros(GRID.shape, bool))
    with pytest.raises(DataFormatError, match=r"000000\.label.*unknown raw label ids \[77\]"):
        read_voxels(tmp_path / "000000", GRID)


def test_truncated_label_file_names_file_and_expected_size(tmp_path: Path) -> None:
    write_voxels(tmp_path / "000000", np.zeros(GRID.shape, np.uint16), np.zeros(GRID.shape, bool))
    path = tmp_path / "000000.label"
    path.write_bytes(path.read_bytes()[:-3])
    with pytest.raises(DataFormatError) as info:
        read_voxels(tmp_path / "000000", GRID)
    msg = str(info.value)
    assert "000000.label" in msg and "truncated" in msg and str(2 * GRID.num_voxels) in msg and "\n" not in msg
    assert not isinstance(info.value, GridMismatchError)


def test_files_of_another_grid_raise_grid_mismatch(tmp_path: Path) -> None:
    other = VoxelGrid(shape=(8, 6, 8), voxel_size=0.2)
    write_voxels(tmp_path / "000000", np.zeros(other.shape, np.uint16), np.zeros(other.shape, bool))
    with pytest.raises(GridMismatchError, match=r"4x6x8.*192 voxels"):
        read_voxels(tmp_path / "000000", GRID)


def test_missing_invalid_file(tmp_path: Path) -> None:
    write_voxels(tmp_path / "000000", np.zeros(GRID.shape, np.uint16), np.zeros(GRID.shape, bool))
    (tmp_path / "000000.invalid").unlink()
    with pytest.raises(DataFormatError, match=r"000000\.invalid: voxel file not found"):
        read_voxels(tmp_path / "000000", GRID)


def test_calib_round_trip_and_camera2_geometry(tmp_path: Path) -> None:
    calib = _calib()
    write_calib(tmp_path / "calib.txt", calib)
    back = read_calib(tmp_path / "calib.txt")
    for key in ("P0", "P1", "P2", "P3", "Tr"):
        np.testing.assert_allclose(getattr(back, key), getattr(calib, key), rtol=1e-11, atol=1e-12)
    lines = (tmp_path / "calib.txt").read_text().splitlines()
    assert [line.split(":")[0] for line in lines] == ["P0", "P1", "P2", "P3", "Tr"]
    assert all(len(line.split()) == 13 for line in lines)
    # K2 [I | t] reproduces P2, and K2 @ velo_to_cam2 equals P2 @ Tr
    np.testing.assert_allclose(back.K2 @ back.velo_to_cam2[:3], back.P2 @ back.Tr, atol=1e-9)


def test_missing_calibration_and_missing_key(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match=r"calib\.txt: calibration file not found"):
        read_calib(tmp_path / "calib.txt")
    write_calib(tmp_path / "calib.txt", _calib())
    text = "\n".join(line for line in (tmp_path / "calib.txt").read_text().splitlines() if not line.startswith("Tr"))
    (tmp_path / "calib.txt").write_text(text)
    with pytest.raises(DataFormatError, match=r"missing calibration key 'Tr'"):
        read_calib(tmp_path / "calib.txt")
    (tmp_path / "calib.txt").write_text("P0: 1 2 3\n")
    with pytest.raises(DataFormatError, match=r"P0 has 3 values, expected 12"):
        read_calib(tmp_path / "calib.txt")


def test_poses_round_trip_and_errors(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, :3, 3] = rng.normal(0, 50, (3, 3))
    write_poses(tmp_path / "poses.txt", poses)
    np.testing.assert_allclose(read_poses(tmp_path / "poses.txt"), poses, rtol=1e-8, atol=1e-9)
    (tmp_path / "poses.txt").write_text("1 0 0 0 0 1 0 0 0 0 1\n")
    with pytest.raises(DataFormatError, match=r"poses\.txt:1: 11 values, expected 12"):
        read_poses(tmp_path / "poses.txt")


def test_image_round_trip_is_rgb(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    image = rng.integers(0, 256, (7, 9, 3), dtype=np.uint8)
    image[0, 0] = (255, 0, 0)
    write_image(tmp_path / "000000.png", image)
    back = read_image(tmp_path / "000000.png")
    np.testing.assert_array_equal(back, image)
    import cv2

    assert tuple(cv2.imread(str(tmp_path / "000000.png"))[0, 0]) == (0, 0, 255)  # stored as a normal PNG (BGR in cv2)


def test_depth_is_millimetres_with_zero_for_sky(tmp_path: Path) -> None:
    depth = np.array([[1.2344, np.inf], [0.0015, 80.0]])
    write_depth(tmp_path / "d.png", depth)
    import cv2

    raw = cv2.imread(str(tmp_path / "d.png"), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16 and raw.tolist() == [[1234, 0], [2, 65535]]
    back = read_depth(tmp_path / "d.png")
    assert back.dtype == np.float32 and np.isinf(back[0, 1])
    np.testing.assert_allclose(back[0, 0], 1.234, atol=1e-6)


def test_bad_images(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="image not found"):
        read_image(tmp_path / "none.png")
    (tmp_path / "junk.png").write_bytes(b"not a png")
    with pytest.raises(DataFormatError, match="not a readable PNG"):
        read_image(tmp_path / "junk.png")
    write_image(tmp_path / "rgb.png", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(DataFormatError, match="16-bit single-channel"):
        read_depth(tmp_path / "rgb.png")


def test_listing_frames(tmp_path: Path) -> None:
    seq = tmp_path / "sequences" / "08"
    for f in (0, 5, 10):
        write_voxels(seq / "voxels" / f"{f:06d}", np.zeros(GRID.shape, np.uint16), np.zeros(GRID.shape, bool))
    for f in range(3):
        write_image(seq / "image_2" / f"{f:06d}.png", np.zeros((2, 2, 3), np.uint8))
    (seq / "voxels" / "notes.label").write_text("x")
    assert list_labelled_frames(tmp_path, "08") == [0, 5, 10]
    assert list_frames(tmp_path, "08") == [0, 1, 2]
    with pytest.raises(DataFormatError, match="sequence folder not found"):
        list_labelled_frames(tmp_path, "09")


# ----------------------------------------------------------------------------- the right camera (image_3)


def test_camera3_geometry_and_baseline_from_p2_p3(tmp_path: Path) -> None:
    write_calib(tmp_path / "calib.txt", _calib())
    calib = read_calib(tmp_path / "calib.txt")
    np.testing.assert_allclose(calib.K3 @ calib.velo_to_cam3[:3], calib.P3 @ calib.Tr, atol=1e-9)
    np.testing.assert_allclose(calib.K3, calib.K2, rtol=0, atol=1e-12)
    # camera 3 sits 0.535 m right of camera 2 (the centres differ by -t); the baseline is KITTI's 0.5379 m
    centre_offset = calib.cam0_to_cam2[:3, 3] - calib.cam0_to_cam3[:3, 3]
    assert 0.53 < centre_offset[0] < 0.54 and np.abs(centre_offset[1:]).max() < 0.004
    assert calib.stereo_baseline_m == pytest.approx((calib.P2[0, 3] - calib.P3[0, 3]) / calib.P2[0, 0])
    assert 0.532 <= calib.stereo_baseline_m <= 0.538
    # the scaled calibrations of every rendered size give the same baseline within 1e-5 m
    for size in ((1220, 370), (320, 96)):
        assert kitti_calib(*size).stereo_baseline_m == pytest.approx(calib.stereo_baseline_m, abs=1e-5)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda P3, P2: P3.__setitem__((0, 0), P3[0, 0] * 1.01), r"left 3x3 blocks differ, expected the same intrinsics"),
        (lambda P3, P2: P3.__setitem__((0, 3), P2[0, 3] + 10.0), r"baseline .* expected > 0"),
        (lambda P3, P2: P3.__setitem__((1, 3), P3[1, 3] + 0.1 * P2[1, 1]), r"offset by .* expected a horizontal offset"),
    ],
)
def test_calib_that_is_not_a_rectified_pair_is_named(tmp_path: Path, change, message: str) -> None:
    calib = _calib()
    P3 = calib.P3.copy()
    change(P3, calib.P2)
    write_calib(tmp_path / "calib.txt", Calib(P0=calib.P0, P1=calib.P1, P2=calib.P2, P3=P3, Tr=calib.Tr))
    bad = read_calib(tmp_path / "calib.txt")
    with pytest.raises(DataFormatError, match=message) as info:
        bad.stereo_baseline_m
    assert str(info.value).startswith(f"{tmp_path / 'calib.txt'}: P2 and P3 are not a rectified stereo pair")
    assert "\n" not in str(info.value)


def _stereo_sequence(root: Path, frames: int = 3, size: tuple[int, int] = (6, 4)) -> Path:
    seq = root / "sequences" / "08"
    write_calib(seq / "calib.txt", _calib())
    for f in range(frames):
        for camera in ("image_2", "image_3"):
            write_image(image_path(root, "08", f, camera), np.zeros((size[1], size[0], 3), np.uint8))
    return seq


def test_image_3_listing_paths_and_cameras(tmp_path: Path) -> None:
    seq = _stereo_sequence(tmp_path)
    assert image_path(tmp_path, "08", 2, "image_3") == seq / "image_3" / "000002.png"
    assert depth_path(tmp_path, "08", 2, "image_3") == seq / "depth_3" / "000002.png"
    assert depth_path(tmp_path, "08", 2) == seq / "depth_2" / "000002.png"
    assert list_frames(tmp_path, "08", "image_3") == [0, 1, 2] == list_frames(tmp_path, "08")
    assert read_image_size(seq / "image_3" / "000001.png") == (6, 4)
    assert sequence_cameras(tmp_path, "08") == ["image_2", "image_3"]
    check_stereo_sequence(tmp_path, "08")
    check_stereo_sequence(tmp_path, "08", [0, 2])
    (seq / "image_3" / "000002.png").unlink()  # an incomplete right camera is not listed as a camera
    assert sequence_cameras(tmp_path, "08") == ["image_2"]
    with pytest.raises(ConfigError, match="camera must be one of image_2, image_3"):
        list_frames(tmp_path, "08", "image_1")


def test_tree_without_image_3_keeps_working(tmp_path: Path) -> None:
    seq = tmp_path / "sequences" / "08"
    for f in range(2):
        write_image(seq / "image_2" / f"{f:06d}.png", np.zeros((2, 2, 3), np.uint8))
    assert list_frames(tmp_path, "08") == [0, 1] and sequence_cameras(tmp_path, "08") == ["image_2"]
    with pytest.raises(DataFormatError, match="folder not found"):
        list_frames(tmp_path, "08", "image_3")


def _one_line(info: pytest.ExceptionInfo, *parts: str) -> None:
    msg = str(info.value)
    assert "\n" not in msg and all(p in msg for p in parts), msg


def test_stereo_check_errors_are_one_line_naming_the_file(tmp_path: Path) -> None:
    seq = _stereo_sequence(tmp_path)
    (seq / "image_3" / "000001.png").unlink()
    with pytest.raises(DataFormatError) as info:
        check_stereo_sequence(tmp_path, "08")
    _one_line(info, str(seq / "image_3" / "000001.png"), "image not found", "image_2/000001.png")
    check_stereo_sequence(tmp_path, "08", [0, 2])  # only the frames asked for are checked

    write_image(seq / "image_3" / "000001.png", np.zeros((4, 5, 3), np.uint8))
    with pytest.raises(DataFormatError) as info:
        check_stereo_sequence(tmp_path, "08")
    _one_line(info, str(seq / "image_3" / "000001.png"), "5x4 pixels, expected 6x4 as image_2/000001.png")

    (seq / "image_3" / "000001.png").write_bytes(b"not a png at all, just text")
    with pytest.raises(DataFormatError) as info:
        check_stereo_sequence(tmp_path, "08")
    _one_line(info, str(seq / "image_3" / "000001.png"), "not a readable PNG")

    write_image(seq / "image_3" / "000001.png", np.zeros((4, 6, 3), np.uint8))
    calib = _calib()
    P3 = calib.P3.copy()
    P3[0, 3] = calib.P2[0, 3]  # camera 3 on camera 2: no baseline
    write_calib(seq / "calib.txt", Calib(P0=calib.P0, P1=calib.P1, P2=calib.P2, P3=P3, Tr=calib.Tr))
    with pytest.raises(DataFormatError) as info:
        check_stereo_sequence(tmp_path, "08")
    _one_line(info, str(seq / "calib.txt"), "not a rectified stereo pair", "expected > 0")

    import shutil

    shutil.rmtree(seq / "image_3")
    with pytest.raises(DataFormatError) as info:
        check_stereo_sequence(tmp_path, "08")
    _one_line(info, str(seq / "image_3"), "folder not found", "image_3/FFFFFF.png")
    with pytest.raises(DataFormatError, match="sequence folder not found"):
        check_stereo_sequence(tmp_path, "09")
