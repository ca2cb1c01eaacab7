"""Checkpoints: round trip, weights_only loading, and a clear error for every mismatch."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from reliocc.classes import NUM_CLASSES
from reliocc.errors import CheckpointError
from reliocc.data.manifest import manifest_hash
from reliocc.methods.base import Method
from reliocc.methods.registry import parse_method
from reliocc.models.config import parse_architecture
from reliocc.models.checkpoint import load_checkpoint, read_checkpoint, save_checkpoint
from reliocc.models.factory import build_model
from reliocc.models.trivial import fit_prior

from tests.reliocc.fake_camera_batch import METHODS, GRID, SMALL_ARCH, make_batch, small_model

MANIFEST = manifest_hash({"dataset": "fake", "frames": 3})
ARCH = parse_architecture(SMALL_ARCH)


def mcd(**changes: float) -> Method:
    return parse_method("mcd", {**METHODS["mcd"], **changes})


@pytest.fixture()
def saved(tmp_path: Path) -> tuple[Path, torch.nn.Module]:
    model = small_model("mcd", seed=5).eval()
    path = tmp_path / "mcd.pt"
    save_checkpoint(path, model, data_manifest_sha256=MANIFEST, extra={"class_weights": [1.0] * NUM_CLASSES})
    return path, model


def test_round_trip_gives_the_same_outputs(saved: tuple[Path, torch.nn.Module]) -> None:
    path, model = saved
    loaded, meta = load_checkpoint(
        path, name="mcd", architecture=ARCH, method=mcd(), grid=GRID, data_manifest_sha256=MANIFEST
    )
    batch = make_batch(1, 2)
    with torch.no_grad():
        torch.testing.assert_close(loaded(batch).logits, model(batch).logits, rtol=0, atol=0)
    assert meta["model"] == "mcd" and meta["extra"]["class_weights"][0] == 1.0 and "state_dict" not in meta
    assert not loaded.training


def test_checkpoint_loads_with_weights_only(saved: tuple[Path, torch.nn.Module]) -> None:
    payload = torch.load(saved[0], weights_only=True)
    assert payload["format"] == "reliocc-checkpoint" and json.loads(payload["meta"])["data_manifest_sha256"] == MANIFEST


def test_test_time_keys_do_not_invalidate_a_checkpoint(saved: tuple[Path, torch.nn.Module]) -> None:
    load_checkpoint(saved[0], method=mcd(test_samples=7))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"name": "baseline"}, "model 'mcd' does not match the expected 'baseline'"),
        ({"architecture": parse_architecture({**SMALL_ARCH, "feature_dim": 16})}, "architecture.feature_dim 8 does not match the expected 16"),
        ({"method": mcd(dropout=0.5)}, "method.dropout 0.2 does not match the expected 0.5"),
        ({"method": parse_method("reliocc", METHODS["reliocc"])}, "method.method 'mcd' does not match the expected 'reliocc'"),
        ({"grid": GRID.downsampled(2)}, "grid"),
        ({"data_manifest_sha256": manifest_hash({"other": 1})}, "trained on data with manifest sha256"),
    ],
)
def test_mismatch_is_a_clear_error(saved: tuple[Path, torch.nn.Module], kwargs: dict, match: str) -> None:
    with pytest.raises(CheckpointError, match=match) as info:
        load_checkpoint(saved[0], **kwargs)
    assert str(saved[0]) in str(info.value) and "\n" not in str(info.value)


def test_bad_files_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="not found"):
        read_checkpoint(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        read_checkpoint(junk)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.ones(2)}, other)
    with pytest.raises(CheckpointError, match="not a reliocc model checkpoint"):
        read_checkpoint(other)


def test_bytes_do_not_depend_on_string_identity(tmp_path: Path) -> None:
    # Equal strings that are, or are not, the same object must give the same file.
    shared = "mcd"
    a = small_model(shared, method={**METHODS["mcd"], "method": shared})
    b = small_model("".join(["m", "cd"]), method={**METHODS["mcd"], "method": "".join(["m", "c", "d"])})
    save_checkpoint(tmp_path / "a.pt", a, data_manifest_sha256=MANIFEST)
    save_checkpoint(tmp_path / "b.pt", b, data_manifest_sha256=MANIFEST)
    assert (tmp_path / "a.pt").read_bytes() == (tmp_path / "b.pt").read_bytes()


def test_weights_that_do_not_fit_are_a_clear_error(tmp_path: Path) -> None:
    model = small_model("baseline")
    path = tmp_path / "baseline.pt"
    save_checkpoint(path, model, data_manifest_sha256=MANIFEST)
    payload = torch.load(path, weights_only=True)
    payload["state_dict"]["head.weight"] = torch.zeros(3, 3)
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="weights do not fit"):
        load_checkpoint(path)


def test_trivial_predictors_round_trip(tmp_path: Path) -> None:
    prior = fit_prior([make_batch(1, 1, seed=s).labels[0] for s in range(3)], GRID, NUM_CLASSES)
    save_checkpoint(tmp_path / "prior.pt", prior, data_manifest_sha256=MANIFEST)
    loaded, meta = load_checkpoint(tmp_path / "prior.pt", name="prior", architecture=ARCH, grid=GRID)
    assert torch.equal(loaded.log_prior, prior.log_prior) and meta["architecture"] is None
    save_checkpoint(tmp_path / "empty.pt", small_model("empty"), data_manifest_sha256=MANIFEST)
    empty, _ = load_checkpoint(tmp_path / "empty.pt", name="empty")
    assert empty.name == "empty"


def test_same_weights_same_bytes_whatever_the_file_name(tmp_path: Path) -> None:
    model = small_model("baseline")
    save_checkpoint(tmp_path / "a.pt", model, data_manifest_sha256=MANIFEST)
    save_checkpoint(tmp_path / "b.pt", model, data_manifest_sha256=MANIFEST)
    assert (tmp_path / "a.pt").read_bytes() == (tmp_path / "b.pt").read_bytes()
