"""``dvc.yaml`` writes every artifact where ``reliocc.layout`` says, so the commands that read them by default
(``reliocc evaluate condition``, ``evaluate model``/``run``, ``train``) find them."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.params import read_tree
from reliocc.imports import ROOT
from reliocc.layout import ATTRIBUTION_VARIANTS, Layout, variant_name


def stage_outs() -> dict[str, list[str]]:
    from dvc.repo import Repo

    with Repo(str(ROOT)) as repo:
        return {stage.addressing: [str(o.def_path) for o in stage.outs] for stage in repo.index.stages}


OUTS = stage_outs()
L = Layout()


def expected(stage: str) -> list[Path] | None:
    kind, _, item = stage.partition("@")
    if kind in ("train", "train_extra"):
        model, _, seed = item.rpartition("-")
        return [L.checkpoint(model, int(seed)), L.train_log(model, int(seed))]
    if kind == "train_lidar":
        model, _, seed = item.rpartition("-")
        assert L.lidar_stage(model, int(seed)) == stage
        return [L.checkpoint(model, int(seed)), L.train_log(model, int(seed))]
    if kind == "reference":
        return [L.checkpoint(item, None)]
    if kind == "calibrate":
        return [L.offline(int(item)), L.calibration_log_folder(int(item))]
    if kind == "evaluate":
        return [L.results("metrics", item), L.results("samples", item), L.results("states", item)]
    if kind == "attribution":
        names = [variant_name(item, v) for v in ATTRIBUTION_VARIANTS]
        return [*(L.results("metrics", n) for n in names), *(L.results("states", n) for n in names)]
    if kind == "condition":
        return [L.condition(item), Path("reports/stereo") / f"{item}.json"]
    if kind == "data":
        return [L.dataset]
    if kind == "stereo":
        return [L.stereo, Path("reports/stereo/train+calib.json")]
    return None


@pytest.mark.parametrize("stage", sorted(OUTS), ids=sorted(OUTS))
def test_stage_outputs_are_the_layouts(stage: str) -> None:
    want = expected(stage)
    if want is None:
        pytest.skip(f"{stage}: no artifact of the layout")
    assert OUTS[stage] == [str(p) for p in want]


def test_the_layout_names_the_stage_of_each_artifact() -> None:
    assert L.checkpoint("baseline", 0) == Path("models/seed0/baseline.pt") and L.checkpoint_stage("baseline", 0) in OUTS
    extra = (read_tree(ROOT / "params.yaml").get("train") or {}).get("extra_seeds") or {}  # the working profile's
    wanted = {L.checkpoint_stage(m, s, extra=True) for m in extra.get("models", []) for s in extra.get("seeds", [])}
    assert wanted == {stage for stage in OUTS if stage.startswith("train_extra@")}
    assert L.checkpoint("prior", None) == Path("models/reference/prior.pt") and L.checkpoint_stage("prior", None) in OUTS
    assert L.calibrator("temps", 0) == Path("models/seed0/offline/temps.pt") and L.calibrator_stage(0) in OUTS
    # The resampled fits live inside the calibrate@S output folder, their clean results inside evaluate@clean's.
    assert L.resampled_calibrator("temps", 0, 2).is_relative_to(L.offline(0))
    assert L.resample_results("metrics", "clean", 0).is_relative_to(L.results("metrics", "clean"))
    assert L.checkpoint("lidar", 0) == Path("models/seed0/lidar.pt") and L.lidar_stage("lidar", 0) in OUTS
    assert L.result("states", "fog-strong", "reliocc", 0) == Path("artifacts/states/fog-strong/seed0/reliocc.npz")
    assert L.result("metrics", "clean", "prior") == Path("reports/metrics/clean/prior.json")
