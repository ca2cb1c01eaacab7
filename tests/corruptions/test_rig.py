"""A stereo rig: the cameras share the scene's draws, draw their own lens and sensor noise, and
``records.json`` holds every camera's record with the rule, so any one camera replays exactly."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import corruptions
from corruptions.base import PER_CAMERA, SHARED
from corruptions.errors import BadParameter, BadRecord
from corruptions.keys import rng_for
from tests.corruptions.conftest import CONDITIONS, CORRUPTED, level, quiet

CAMERAS = corruptions.STEREO_CAMERAS
WINDOW = list(range(40))


def rig_for(condition: str, frames=WINDOW, sequence: str = "08", **change) -> dict[str, corruptions.Record]:
    name, sev, table = level(condition)
    if change:
        table = dataclasses.replace(table, **change)
    return corruptions.sample_rig(name, sev, table, seed=0, sequence=sequence, frames=frames)


@pytest.mark.parametrize("condition", CONDITIONS)
def test_cameras_agree_on_every_shared_draw_and_differ_on_their_own(condition) -> None:
    rig = rig_for(condition)
    left, right = rig["image_2"], rig["image_3"]
    assert (left.camera, right.camera) == CAMERAS
    corruptions.check_rig_agreement(left, right)
    for group in corruptions.rig_groups(left):
        assert not group.sequence_fields or group.sharing == SHARED  # per-camera draws are all per frame
        for f in group.sequence_fields:
            assert getattr(left.sequence_params, f) == getattr(right.sequence_params, f)
        for f in group.frame_fields:
            same = [getattr(a, f) == getattr(b, f) for a, b in zip(left.frame_params, right.frame_params)]
            assert all(same) if group.sharing == SHARED else not any(same), (group.name, f)


@pytest.mark.parametrize("name", ["clean", *corruptions.names()])
@pytest.mark.parametrize("per_camera", [False, True])
def test_every_record_field_is_in_exactly_one_group(name, per_camera) -> None:
    spec = corruptions.get(name)
    condition = "clean" if name == "clean" else f"{name}-weak"
    change = {"per_camera": per_camera} if name == "frame_drop" else {}
    record = rig_for(condition, frames=[0], **change)["image_2"]
    groups = corruptions.rig_groups(record)
    assert len({g.name for g in groups}) == len(groups)
    seq = [f for g in groups for f in g.sequence_fields]
    frame = [f for g in groups for f in g.frame_fields]
    assert sorted(seq) == sorted(f.name for f in dataclasses.fields(spec.sequence_params_type))
    assert sorted(frame) == sorted(f.name for f in dataclasses.fields(spec.frame_params_type))


def test_the_rule_per_corruption() -> None:
    """The table of docs/corruptions.md, as the library states it."""
    expected = {
        "fog": {"medium": SHARED, "sensor_model": SHARED, "sensor_noise": PER_CAMERA},
        "sunlight": {"sun": SHARED, "veil": SHARED, "ghosts": SHARED, "sensor_model": SHARED, "sensor_noise": PER_CAMERA},
        "rain": {"veil": SHARED, "fall": SHARED, "streaks": PER_CAMERA, "sensor_model": SHARED, "sensor_noise": PER_CAMERA},
        "snow": {"veil": SHARED, "fall": SHARED, "flakes": PER_CAMERA, "sensor_model": SHARED, "sensor_noise": PER_CAMERA},
        "frame_drop": {"level": SHARED, "drops": SHARED},
    }
    for name, groups in expected.items():
        record = rig_for(f"{name}-strong", frames=[0])["image_2"]
        assert {g.name: g.sharing for g in corruptions.rig_groups(record)} == groups
    per_camera = rig_for("frame_drop-strong", frames=[0], per_camera=True)["image_2"]
    assert {g.name: g.sharing for g in corruptions.rig_groups(per_camera)}["drops"] == PER_CAMERA


def test_shared_draws_are_those_of_the_camera_less_key() -> None:
    """A shared draw does not depend on the camera: it is the draw of the key without one (format 1's)."""
    name, sev, table = level("fog-strong")
    u = float(rng_for(0, "fog", "strong", "08").random())
    expected = table.airlight[0] + (table.airlight[1] - table.airlight[0]) * u
    for camera in ("image_2", "image_3", "cam_left"):
        record = corruptions.sample(name, sev, table, seed=0, sequence="08", frames=[0], camera=camera)
        assert record.sequence_params.airlight == expected


@pytest.mark.parametrize("mode", ["black", "stale"])
def test_frame_drop_loses_rig_frames_by_default(mode) -> None:
    rig = rig_for("frame_drop-strong", mode=mode)
    assert rig["image_2"].frame_params == rig["image_3"].frame_params
    assert any(rig["image_2"].dropped()) and not rig["image_2"].sequence_params.per_camera


@pytest.mark.parametrize("mode", ["black", "stale"])
def test_frame_drop_per_camera_is_independent_and_stale_per_camera(mode) -> None:
    n = 2000
    rig = rig_for("frame_drop-weak", frames=list(range(n)), mode=mode, per_camera=True)
    left, right = (np.array(rig[c].dropped()) for c in CAMERAS)
    p = rig["image_2"].sequence_params.probability
    for lost in (left, right):
        assert abs(lost.mean() - p) < 4 * math.sqrt(p * (1 - p) / n)
    both = (left & right).mean()
    assert abs(both - p * p) < 4 * math.sqrt(p * p * (1 - p * p) / n)  # independent Bernoulli draws
    if mode == "stale":
        for camera, lost in zip(CAMERAS, (left, right)):
            for i, fp in enumerate(rig[camera].frame_params):
                if fp.dropped:
                    kept = [j for j in range(i) if not lost[j]]
                    assert fp.source == (kept[-1] if kept else None), (camera, i)


def test_frame_drop_per_camera_outputs_follow_each_camera(stereo) -> None:
    name, sev, table = level("frame_drop-strong")
    table = dataclasses.replace(table, per_camera=True, mode="stale")
    for camera in CAMERAS:
        frames = stereo[camera][0]
        out, record = corruptions.corrupt(frames, name, sev, table, seed=0, sequence="08", camera=camera)
        for i, fp in enumerate(record.frame_params):
            expected = frames[i] if not fp.dropped else (frames[fp.source] if fp.source is not None else 0 * frames[i])
            assert np.array_equal(out[i], expected)


def test_disagreement_is_one_line_naming_the_draw() -> None:
    rig = rig_for("fog-strong", frames=[0, 1])
    left, right = rig["image_2"], rig["image_3"]
    tampered = dataclasses.replace(right, sequence_params=dataclasses.replace(right.sequence_params, airlight=0.1))
    with pytest.raises(BadRecord, match="'medium'.*airlight") as exc:
        corruptions.check_rig_agreement(left, tampered)
    assert "\n" not in str(exc.value)
    drops = rig_for("frame_drop-strong", frames=[0, 1, 2])
    flipped = tuple(dataclasses.replace(p, dropped=not p.dropped, source=None) for p in drops["image_3"].frame_params)
    with pytest.raises(BadRecord, match="'drops'.*frame 0"):
        corruptions.check_rig_agreement(drops["image_2"], dataclasses.replace(drops["image_3"], frame_params=flipped))
    other_seq = rig_for("fog-strong", frames=[0], sequence="09")["image_3"]
    with pytest.raises(BadRecord, match="not of one rig: sequence"):
        corruptions.check_rig_agreement(left, other_seq)
    with pytest.raises(BadRecord, match="filed under"):
        corruptions.check_rig({"image_3": left})
    # per-camera draws may differ freely; windows of one rig agree where they overlap
    corruptions.check_rig_agreement(rig_for("rain-strong", frames=[0, 1])["image_2"], rig_for("rain-strong", frames=[1, 2])["image_3"])


def test_bad_camera_ids() -> None:
    name, sev, table = level("fog-weak")
    for camera in ("", 3, None):
        with pytest.raises(BadParameter, match="camera id"):
            corruptions.sample(name, sev, table, seed=0, sequence="08", frames=[0], camera=camera)  # type: ignore[arg-type]
    with pytest.raises(BadParameter, match="distinct"):
        corruptions.sample_rig(name, sev, table, seed=0, sequence="08", frames=[0], cameras=["image_2", "image_2"])


@pytest.mark.parametrize("condition", CONDITIONS)
def test_records_document_replays_any_camera_exactly(condition, stereo) -> None:
    name, sev, table = level(condition)
    outputs, records = {}, {}
    for camera in CAMERAS:
        frames, depth, k = stereo[camera]
        outputs[camera], records[camera] = corruptions.corrupt(
            frames, name, sev, table, seed=0, sequence="08", depth=depth, intrinsics=k, camera=camera
        )
    document = json.loads(json.dumps(corruptions.records_document(name, sev, table, 0, {"08": records})))
    assert set(document["sequences"]["08"]) == set(CAMERAS)
    assert document["rig"]["cameras"] == list(CAMERAS)
    groups = {g.name: g.sharing for g in corruptions.rig_groups(records["image_2"])}
    assert document["rig"]["groups"] == groups
    assert corruptions.rig_records_from_document(document) == {"08": records}
    for camera in CAMERAS:
        frames, depth, k = stereo[camera]
        replayed = corruptions.records_from_document(document, camera=camera)["08"]
        assert replayed == records[camera]
        for f in (3, 1):  # one stored frame of one camera
            if condition.startswith("frame_drop") and replayed.frame_params[f].source is not None:
                continue  # a stale frame needs its source frame too (tested in test_frame_drop)
            again = corruptions.apply(frames[[f]], replayed.subset([f]), depth=depth[[f]], intrinsics=k)
            assert np.array_equal(again[0], outputs[camera][f]), (camera, f)


def test_single_camera_documents_keep_working() -> None:
    """The pipeline's current call: ``{sequence: record}`` files each record under its own camera."""
    name, sev, table = level("rain-weak")
    record = corruptions.sample(name, sev, table, seed=0, sequence="08", frames=[0, 1])
    document = corruptions.records_document(name, sev, table, 0, {"08": record})
    assert list(document["sequences"]["08"]) == ["image_2"] and document["rig"]["cameras"] == ["image_2"]
    assert corruptions.records_from_document(document)["08"] == record
    with pytest.raises(BadRecord, match="no record of camera 'image_3'"):
        corruptions.records_from_document(document, camera="image_3")


def test_bad_documents() -> None:
    name, sev, table = level("fog-weak")
    rig = rig_for("fog-weak", frames=[0])
    good = json.loads(json.dumps(corruptions.records_document(name, sev, table, 0, {"08": rig})))
    old = dict(good, format=1)
    with pytest.raises(BadRecord, match="format 1 predates cameras") as exc:
        corruptions.records_from_document(old)
    assert "\n" not in str(exc.value)
    with pytest.raises(BadRecord, match="format 1 predates cameras"):
        corruptions.record_from_json(dict(good["sequences"]["08"]["image_2"], format=1))
    edited = json.loads(json.dumps(good))
    edited["rig"]["groups"]["medium"] = PER_CAMERA
    with pytest.raises(BadRecord, match="'rig' section"):
        corruptions.records_from_document(edited)
    misfiled = json.loads(json.dumps(good))
    misfiled["sequences"]["08"]["image_9"] = misfiled["sequences"]["08"].pop("image_3")
    with pytest.raises(BadRecord, match="filed under 'image_9'"):
        corruptions.records_from_document(misfiled)
    tampered = json.loads(json.dumps(good))
    tampered["sequences"]["08"]["image_3"]["sequence_params"]["airlight"] = 0.5
    with pytest.raises(BadRecord, match="shared draw 'medium'"):
        corruptions.records_from_document(tampered)
    with pytest.raises(BadRecord, match="does not belong"):
        corruptions.records_document(name, "strong", table, 0, {"08": rig})


def test_the_sun_is_at_one_pixel_in_both_cameras(stereo) -> None:
    """Rectified cameras, same K: a direction at infinity lands on the same pixel, so one glare map."""
    outs = {}
    for camera in CAMERAS:
        frames = stereo[camera][0]
        outs[camera], record = corruptions.corrupt(frames, *quiet("sunlight-strong"), seed=0, sequence="08", camera=camera)
    p = record.sequence_params
    h, w = stereo["image_2"][0].shape[1:3]
    u, v = int(p.centre_u * w), int(p.centre_v * h)
    for camera in CAMERAS:
        assert (outs[camera][:, v, u] >= 254).all()
    grey = np.full((1, h, w, 3), 100, np.uint8)  # the same frame in both cameras: the same bytes
    a, b = (corruptions.corrupt(grey, *level("sunlight-strong"), seed=0, sequence="08", camera=c)[0] for c in CAMERAS)
    assert np.array_equal(a, b)


def test_fog_and_rain_veil_is_one_medium_each_camera_with_its_own_depth(stereo) -> None:
    for condition in ("fog-strong", "rain-strong"):
        outs = {}
        for camera in CAMERAS:
            frames, depth, k = stereo[camera]
            outs[camera], _ = corruptions.corrupt(frames, *quiet(condition), seed=0, sequence="08", depth=depth, camera=camera)
        sky = [~np.isfinite(stereo[c][1]) for c in CAMERAS]
        left_sky, right_sky = outs["image_2"][sky[0]], outs["image_3"][sky[1]]
        if condition.startswith("fog"):  # the sky becomes the one airlight in both
            assert np.array_equal(np.unique(left_sky), np.unique(right_sky)) and np.unique(left_sky).size == 1
        left, right = outs["image_2"], outs["image_3"]
        assert not np.array_equal(left, right)  # other viewpoints, other depth


def test_rain_streaks_are_drawn_per_lens() -> None:
    rig = rig_for("rain-strong", frames=[0])
    masks = [
        corruptions.rain.streak_mask(rig[c].sequence_params, rig[c].frame_params[0], np.full((80, 200), np.inf, np.float32))
        for c in CAMERAS
    ]
    assert masks[0].any() and masks[1].any() and not np.array_equal(masks[0], masks[1])


@pytest.mark.parametrize("condition", CORRUPTED)
def test_right_camera_bytes_do_not_depend_on_the_window(condition, stereo) -> None:
    frames, depth, k = stereo["image_3"]
    name, sev, table = level(condition)
    whole, _ = corruptions.corrupt(frames, name, sev, table, seed=0, sequence="08", depth=depth, intrinsics=k, camera="image_3")
    for f in range(len(frames)):
        if condition.startswith("frame_drop"):
            record = corruptions.sample(name, sev, table, seed=0, sequence="08", frames=[f], camera="image_3")
            if record.frame_params[0].source is not None:
                continue
        part, _ = corruptions.corrupt(frames[[f]], name, sev, table, seed=0, sequence="08", frame_indices=[f],
                                      depth=depth[[f]], intrinsics=k, camera="image_3")
        assert np.array_equal(part[0], whole[f]), f
