"""The project skeleton: params validation and the root command line."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from pipeline.cli import app
from pipeline.params import ParamsError
from tests.params_sections import load_all as load_params

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("path", ["params.yaml", "configs/tiny.yaml"])
def test_params_files_validate(path: str) -> None:
    params = load_params(ROOT / path)
    assert params.data.window >= 0


def test_unknown_key_is_one_line_error(tmp_path: Path) -> None:
    text = (ROOT / "params.yaml").read_text().replace("  window:", "  windoww:", 1)
    bad = tmp_path / "params.yaml"
    bad.write_text(text)
    with pytest.raises(ParamsError) as info:
        load_params(bad)
    message = str(info.value)
    assert "\n" not in message and "data.windoww: unknown key (did you mean 'window'?)" in message and str(bad) in message
    assert "more" not in message  # the missing 'window' is the typo's echo, not another error


def test_wrong_type_names_key_and_value(tmp_path: Path) -> None:
    with pytest.raises(ParamsError, match=r"data\.window.*'many'"):
        load_params(ROOT / "params.yaml", ["data.window=many"])


def test_override_unknown_key_rejected() -> None:
    with pytest.raises(ParamsError, match="data.sequnces"):
        load_params(ROOT / "params.yaml", ["data.sequnces=3"])


def test_override_applies() -> None:
    assert load_params(ROOT / "params.yaml", ["data.window=2"]).data.window == 2


def test_root_app_help() -> None:
    result = CliRunner().invoke(app, ["--help"])
    assert result.exit_code == 0 and "data" in result.output


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("evaluate.models=[baseline, relioc]", "evaluate.models: unknown 'relioc' (did you mean 'reliocc'?)"),
        ("evaluate.references=[empty, mean]", "evaluate.references: unknown 'mean'"),
        ("evaluate.calibrators=[temp]", "evaluate.calibrators: unknown 'temp' (did you mean 'temps'?)"),
        ("evaluate.models=[baseline, baseline]", "listed twice"),
        ("evaluate.conditions={clean: {corruption: clean, severity: none}, hail-strong: {corruption: hail, severity: strong}}",
         "evaluate.conditions: unknown 'hail-strong'"),
        ("evaluate.conditions={clean: {corruption: clean, severity: none}, fog-medium: {corruption: fog, severity: medium}}",
         "evaluate.conditions: unknown 'fog-medium'"),
        ("evaluate.conditions={clean: {corruption: clean, severity: none}, fog-strong: {corruption: rain, severity: strong}}",
         "must be {corruption: fog, severity: strong}"),
        ("report.map_condition=fog-weak", "report.map_condition: unknown 'fog-weak'"),
    ],
)
def test_names_in_evaluate_must_exist(override: str, expected: str) -> None:
    base = ["evaluate.conditions={clean: {corruption: clean, severity: none}, fog-strong: {corruption: fog, severity: strong}}"]
    overrides = [override] if override.startswith("evaluate.conditions") else [*base, override]
    with pytest.raises(ParamsError) as info:
        load_params(ROOT / "params.yaml", overrides)
    message = str(info.value)
    assert "\n" not in message and expected in message and "params.yaml" in message
