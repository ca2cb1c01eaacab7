"""The pipeline's ``corruptions`` params section holds the library's own levels, new keys included."""

from __future__ import annotations

import pytest
import yaml
from pydantic import ValidationError

import corruptions
from pipeline.params import ParamsError
from pipeline.params.corruptions import CorruptionsParams
from tests.corruptions.conftest import PARAMS, ROOT


def section() -> dict:
    return yaml.safe_load((ROOT / "configs" / "tiny.yaml").read_text())["corruptions"]


def tables(params: CorruptionsParams) -> dict:
    return {c: {s: params.condition(c if c == "clean" else f"{c}-{s}")[2] for s in params.levels(c)} for c in corruptions.names()}


def test_params_and_tiny_hold_the_same_levels() -> None:
    main = yaml.safe_load((ROOT / "params.yaml").read_text())["corruptions"]
    assert tables(CorruptionsParams.model_validate(main)) == tables(CorruptionsParams.model_validate(section()))


def test_the_pipeline_reads_the_levels_the_library_reads() -> None:
    """The tests' own reader (through ``severity_from_mapping``) and the pipeline agree on every level."""
    params = CorruptionsParams.model_validate(section())
    assert params.conditions() == PARAMS.conditions()
    for name in corruptions.names():
        for severity, table in params.levels(name).items():
            assert isinstance(table, corruptions.get(name).severity_type), (name, severity)
            assert table == PARAMS.severity(name, severity)


def test_new_keys_default_and_switch() -> None:
    """``sensor_noise`` (fog, rain, sunlight; default true) and ``per_camera`` (frame_drop; default false)."""
    s = section()
    params = CorruptionsParams.model_validate(s)
    assert params.condition("fog-strong")[2].sensor_noise is True
    assert params.condition("frame_drop-weak")[2].per_camera is False
    s["fog"]["strong"]["sensor_noise"] = False
    s["frame_drop"]["weak"]["per_camera"] = True
    params = CorruptionsParams.model_validate(s)
    assert params.condition("fog-strong")[2].sensor_noise is False
    assert params.condition("frame_drop-weak")[2].per_camera is True


@pytest.mark.parametrize(
    "edit",
    [
        lambda s: s["fog"]["strong"].update(betta_per_m=0.1),  # unknown key
        lambda s: s["fog"]["strong"].pop("airlight"),  # missing key
        lambda s: s["fog"]["strong"].update(sensor_noise="maybe"),
        lambda s: s["frame_drop"]["weak"].update(mode="grey"),
        lambda s: s["frame_drop"]["weak"].update(probability=2.0),
        lambda s: s["rain"].update({"very-strong": s["rain"]["strong"]}),  # '-' would break condition names
        lambda s: s.update(hail={}),  # not a corruption
        lambda s: s.pop("snow"),  # every registered corruption has its mapping
    ],
)
def test_bad_sections_are_rejected(edit) -> None:
    """At load (the section's shape) or when a stage asks for the corruption's levels (its tables)."""
    s = section()
    edit(s)
    with pytest.raises((ValidationError, corruptions.CorruptionError, ParamsError)) as caught:
        params = CorruptionsParams.model_validate(s)
        for name in corruptions.names():
            params.levels(name)
    if isinstance(caught.value, ParamsError):
        assert str(caught.value).startswith("corruptions.") and "\n" not in str(caught.value)


def test_users_can_add_a_level() -> None:
    s = section()
    s["fog"]["medium"] = dict(s["fog"]["strong"], beta_per_m=0.03)
    params = CorruptionsParams.model_validate(s)
    assert "fog-medium" in params.conditions()
    assert params.condition("fog-medium")[2].beta_per_m == 0.03


def test_override_from_the_command_line() -> None:
    from pipeline.params import load_params

    params = load_params(ROOT / "configs" / "tiny.yaml", ["corruptions.fog.strong.beta_per_m=0.03"], corruptions=CorruptionsParams)
    assert params.corruptions.condition("fog-strong")[2].beta_per_m == 0.03
