"""Profile overlays: only the keys they change, comments and layout of the target kept."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.params import ParamsError
from pipeline.params.overlay import apply_overlay, main
from tests.params_sections import default_profile_text, load_all

REPO = Path(__file__).resolve().parents[2]


def test_seeds_profile_changes_only_its_keys(tmp_path: Path) -> None:
    target = tmp_path / "params.yaml"
    target.write_text(default_profile_text())
    apply_overlay(REPO / "configs" / "seeds.yaml", target)
    before, after = default_profile_text().splitlines(), target.read_text().splitlines()
    changed = [(a, b) for a, b in zip(before, after) if a != b]
    assert len(before) == len(after) and len(changed) == 4  # seeds, extra seeds, models, calibrators: on their own lines
    assert all(b.split("#")[1:] == a.split("#")[1:] for a, b in changed)  # their comments kept
    p = load_all(target)
    assert p.train.seeds == (0, 1, 2, 3, 4) and p.evaluate.models == ["baseline", "reliocc"]
    assert p.evaluate.calibrators == ["temps", "reliocc_cal"] and p.train.seeds_of("reliocc") == (0, 1, 2, 3, 4)


def test_unknown_key_is_one_line_and_nothing_is_written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "params.yaml"
    target.write_text(default_profile_text())
    overlay = tmp_path / "typo.yaml"
    overlay.write_text("train:\n  seed: [1]\n")
    with pytest.raises(ParamsError, match=r"typo.yaml: train.seed: not a key"):
        apply_overlay(overlay, target)
    assert main([str(overlay), str(target)]) == 1
    assert capsys.readouterr().err.count("\n") == 1
    assert target.read_text() == default_profile_text()
