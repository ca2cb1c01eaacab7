"""The ``corruptions`` params section: typed levels, unknown keys rejected, conversion to the library."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from pydantic import ValidationError

import corruptions
from pipeline.params.corruptions import CorruptionsParams
from tests.corruptions.conftest import ROOT


def section() -> dict:
    return yaml.safe_load((ROOT / "configs" / "tiny.yaml").read_text())["corruptions"]


def test_params_and_tiny_hold_the_same_levels() -> None:
    main = yaml.safe_load((ROOT / "params.yaml").read_text())["corruptions"]
    assert CorruptionsParams.model_validate(main) == CorruptionsParams.model_validate(section())


def test_every_level_converts_to_the_library_dataclass() -> None:
    params = CorruptionsParams.model_validate(section())
    for name, levels in params.tables().items():
        for severity, table in levels.items():
            assert isinstance(table, corruptions.get(name).severity_type), (name, severity)
    assert params.severity("clean", "none") == corruptions.CleanSeverity()


@pytest.mark.parametrize(
    "edit",
    [
        lambda s: s["fog"]["strong"].update(betta_per_m=0.1),  # unknown key
        lambda s: s["fog"]["strong"].pop("airlight"),  # missing key
        lambda s: s["frame_drop"]["weak"].update(mode="grey"),
        lambda s: s["frame_drop"]["weak"].update(probability=2.0),
        lambda s: s["rain"].update({"very-strong": s["rain"]["strong"]}),  # '-' would break condition names
        lambda s: s.update(snow={}),
    ],
)
def test_bad_sections_are_rejected(edit) -> None:
    s = section()
    edit(s)
    with pytest.raises(ValidationError):
        CorruptionsParams.model_validate(s)


def test_users_can_add_a_level() -> None:
    s = section()
    s["fog"]["medium"] = dict(s["fog"]["strong"], beta_per_m=0.03)
    params = CorruptionsParams.model_validate(s)
    assert "fog-medium" in params.conditions()
    assert params.severity("fog", "medium").beta_per_m == 0.03


def test_override_from_the_command_line(tmp_path: Path) -> None:
    from pipeline.params import load_params

    params = load_params(ROOT / "configs" / "tiny.yaml", ["corruptions.fog.strong.beta_per_m=0.03"])
    assert params.corruptions.severity("fog", "strong").beta_per_m == 0.03
