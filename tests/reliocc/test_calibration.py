"""Offline calibrators: temperature recovery, identity at init, argmax, files, determinism, errors."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import torch.nn.functional as F
import yaml
from torch import nn

from reliocc.calibration.config import OfflineConfigs
from reliocc.calibration.files import load_calibrator, save_calibrator
from reliocc.calibration.fitting import fit_calibrator
from reliocc.calibration.registry import CALIBRATORS, CONFIG_SECTIONS, build_calibrator
from reliocc.schema import parse
from reliocc.errors import CheckpointError, ConfigError
from reliocc.models.outputs import VoxelOutputs
from tests.reliocc.calibration_case import known_temperature_case

ROOT = Path(__file__).resolve().parents[2]
C, D = 20, 24
METHODS = list(CALIBRATORS)


def offline_sections(path: Path = ROOT / "params.yaml") -> OfflineConfigs:
    """The ``models.offline`` sections of a params file (the library's own config dataclasses)."""
    return parse(OfflineConfigs, yaml.safe_load(path.read_text())["models"]["offline"], "models.offline")


def config(method: str, **changes: object) -> dict:
    return {**dataclasses.asdict(getattr(offline_sections(), CONFIG_SECTIONS[method])), **changes}


def synthetic(n: int, t_true: float, seed: int = 0) -> tuple[VoxelOutputs, nn.Linear, torch.Tensor]:
    """The known-temperature case (``calibration_case``) at this file's C and D."""
    return known_temperature_case(n, t_true, num_classes=C, feature_dim=D, seed=seed)


def fit(method: str, outputs: VoxelOutputs, head: nn.Module, *, seed: int = 1, steps: int = 600,
        batch_size: int = 2000, **changes):
    cal = build_calibrator(method, config(method, **changes), C, D)
    report = fit_calibrator(cal, outputs, head=head, epochs=1000, max_steps=steps, lr=3e-3, batch_size=batch_size,
                     generator=torch.Generator().manual_seed(seed))
    return cal, report


def nll(probs: torch.Tensor, labels: torch.Tensor) -> float:
    return float(-probs.gather(1, labels[:, None]).clamp_min(1e-30).log().mean())


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """Tiny tensors: one thread is fastest and immune to oversubscription of shared cores."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def data() -> tuple[VoxelOutputs, nn.Linear, torch.Tensor]:
    return synthetic(20_000, t_true=2.5)


# ---------------------------------------------------------------------- temperature recovery
T_TRUE = 2.5


def effective_inverse_temperature(cal, outputs: VoxelOutputs) -> torch.Tensor:
    """Per voxel (and class) factor that multiplies the logits inside the softmax."""
    with torch.no_grad():
        if cal.name == "temps":
            return 1.0 / cal.temperature.expand(len(outputs))
        if cal.name in ("metac", "metac_keep"):
            return 1.0 / cal.temperature.expand(len(outputs))
        if cal.name == "depts":
            return 1.0 / cal.temperature(outputs.logits, outputs.depth)
        if cal.name == "diris":
            return torch.diagonal(cal.weight).detach()
        sigma = cal.sigma(outputs.features)
        return cal.diag_weight[None, :] / cal.temperature(sigma)[:, None]


@pytest.mark.parametrize("method", METHODS)
def test_recovers_known_temperature(method: str, data) -> None:
    outputs, head, true_probs = data
    scalar = method in ("temps", "metac", "metac_keep", "depts")
    # A scalar temperature is cheap to fit: give it the steps Adam needs to settle (its step shrinks
    # near the optimum), and hold it to 3 %.
    temperature_only = scalar or method == "reliocc_cal_noaffine"  # T alone moves ~lr per step: give it the steps
    cal, report = fit(method, outputs, head, steps=1500 if temperature_only else 600,
                      batch_size=800 if scalar else 2000)
    inverse = effective_inverse_temperature(cal, outputs)
    with torch.no_grad():
        probs = cal(outputs.logits, features=outputs.features, depth=outputs.depth)
    assert report.steps > 0
    # Scalar-temperature methods: within 3 %. Methods with a matrix or per-class weights: the mean
    # factor within 15 %, since W's other entries share the work.
    tolerance = 0.03 if scalar else 0.15
    assert float(inverse.mean()) == pytest.approx(1.0 / T_TRUE, rel=tolerance)
    if method == "depts":  # the same product alpha(d) T at every depth
        assert float(inverse.std() / inverse.mean()) < 0.05
    accepted = cal.accepted(outputs.logits) if method.startswith("metac") else torch.ones(len(outputs), dtype=torch.bool)
    fitted = nll(probs[accepted], outputs.labels[accepted])
    truth = nll(true_probs[accepted], outputs.labels[accepted])
    raw = nll(outputs.logits[accepted].softmax(-1), outputs.labels[accepted])
    assert raw - truth > 0.3  # the synthetic network really is overconfident
    assert abs(fitted - truth) < 0.02


@pytest.mark.parametrize("method", METHODS)
def test_unfitted_calibrator_is_the_softmax(method: str, data) -> None:
    outputs, _, _ = data
    cal = build_calibrator(method, config(method), C, D)
    cal.reset_parameters(torch.Generator().manual_seed(0))
    probs = cal(outputs.logits, features=outputs.features, depth=outputs.depth)
    expected = outputs.logits.softmax(-1)
    if method == "depts":  # T2 starts at 0.9 for low-entropy voxels, T1 at 1.0 for the others
        high = torch.special.entr(expected).sum(-1) > config("depts")["threshold"]
        expected = torch.where(high[:, None], expected, (outputs.logits / 0.9).softmax(-1))
    torch.testing.assert_close(probs, expected, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(probs.sum(-1), torch.ones(len(outputs)))


# ---------------------------------------------------------------------- argmax
EXPECTED_PRESERVES = {
    "temps": True, "diris": False, "metac": False, "metac_keep": True, "depts": True,
    "reliocc_cal": False, "reliocc_cal_scale": False, "reliocc_cal_abs": False, "reliocc_cal_rel": False,
    "reliocc_cal_noaffine": True,
}


@pytest.mark.parametrize("method", METHODS)
def test_preserves_argmax_flag(method: str) -> None:
    assert build_calibrator(method, config(method), C, D).preserves_argmax is EXPECTED_PRESERVES[method]
    if method.startswith("reliocc_cal"):
        assert build_calibrator(method, config(method, affine=False), C, D).preserves_argmax is True


@pytest.mark.parametrize(("method", "changes"), [("temps", {}), ("metac_keep", {}), ("depts", {}), ("reliocc_cal", {"affine": False}),
                                                 ("reliocc_cal_scale", {"affine": False})])
def test_argmax_unchanged_for_methods_that_claim_it(method: str, changes: dict, data) -> None:
    outputs, head, _ = data
    cal, _ = fit(method, outputs, head, steps=100, **changes)
    # Push the fitted parameters to extremes too: negative depth slope, large sigma slope.
    with torch.no_grad():
        if method == "depts":
            cal.k1.fill_(-1.0)
        if method.startswith("reliocc_cal"):
            cal.k1.fill_(-3.0)
        logits = torch.randn(5000, C, generator=torch.Generator().manual_seed(3)) * 8
        features = torch.randn(5000, D, generator=torch.Generator().manual_seed(4)) * 3
        depth = torch.rand(5000, generator=torch.Generator().manual_seed(5)) * 80
        probs = cal(logits, features=features, depth=depth)
    assert torch.isfinite(probs).all()
    assert torch.equal(probs.argmax(-1), logits.argmax(-1))


def test_diris_and_affine_reliocc_can_change_the_argmax() -> None:
    """The False flags are honest: a reachable parameter value flips the prediction."""
    logits = torch.tensor([[2.0, 1.0, 0.0] + [-5.0] * (C - 3)])
    diris = build_calibrator("diris", config("diris"), C, D)
    rel = build_calibrator("reliocc_cal", config("reliocc_cal"), C, D)
    with torch.no_grad():
        diris.bias[1] = 5.0
        rel.bias[1] = 5.0
    assert int(diris(logits).argmax()) == 1
    assert int(rel(logits, features=torch.zeros(1, D)).argmax()) == 1


# ---------------------------------------------------------------------- files
@pytest.mark.parametrize("method", METHODS)
def test_save_load_round_trip(method: str, data, tmp_path: Path) -> None:
    outputs, head, _ = data
    cal, _ = fit(method, outputs, head, steps=20)
    path = tmp_path / f"{method}.pt"
    save_calibrator(path, cal, {"checkpoint_sha256": "ab" * 32, "epochs": 3, "nested": {"x": [1.5, None]}})
    loaded = load_calibrator(path)
    assert type(loaded) is type(cal) and loaded.config_dict() == cal.config_dict()
    assert loaded.meta == {"checkpoint_sha256": "ab" * 32, "epochs": 3, "nested": {"x": [1.5, None]}}
    assert not loaded.training and loaded.preserves_argmax == cal.preserves_argmax
    with torch.no_grad():
        a = cal(outputs.logits[:500], features=outputs.features[:500], depth=outputs.depth[:500])
        b = loaded(outputs.logits[:500], features=outputs.features[:500], depth=outputs.depth[:500])
    assert torch.equal(a, b)
    assert not list(tmp_path.glob(".*.tmp"))  # atomic write left no temporary behind


def _one_line(exc: pytest.ExceptionInfo, path: Path) -> str:
    message = str(exc.value)
    assert "\n" not in message and str(path) in message
    return message


def test_load_errors_are_one_line(tmp_path: Path) -> None:
    missing = tmp_path / "nope.pt"
    with pytest.raises(CheckpointError, match="not found") as exc:
        load_calibrator(missing)
    _one_line(exc, missing)

    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"this is not a torch file")
    with pytest.raises(CheckpointError, match="not a readable calibrator") as exc:
        load_calibrator(garbage)
    _one_line(exc, garbage)

    model_like = tmp_path / "model.pt"
    torch.save({"state_dict": {}, "model": "baseline"}, model_like)
    with pytest.raises(CheckpointError, match="not a reliocc calibrator") as exc:
        load_calibrator(model_like)
    _one_line(exc, model_like)

    good = tmp_path / "temps.pt"
    save_calibrator(good, build_calibrator("temps", config("temps"), C, D))
    payload = torch.load(good, weights_only=True)
    for key, value, pattern in [
        ("version", 99, "version 99"),
        ("method", "nope", "unknown calibration method"),
        ("state_dict", {"log_temperature": torch.zeros(3)}, r"'log_temperature' has shape \(3,\), expected \(\)"),
        ("state_dict", {"log_temperature": torch.zeros(()), "x": torch.zeros(1)}, "unexpected key 'x'"),
        ("state_dict", {}, "lacks 'log_temperature'"),
        ("config", {"init_temperature": -1.0}, "init_temperature must be > 0"),
    ]:
        bad = tmp_path / f"bad-{key}.pt"
        torch.save({**payload, key: value}, bad)
        with pytest.raises(CheckpointError, match=pattern) as exc:
            load_calibrator(bad)
        _one_line(exc, bad)


def test_meta_must_be_plain(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="meta"):
        save_calibrator(tmp_path / "x.pt", build_calibrator("temps", config("temps"), C, D), {"a": torch.zeros(1)})
    assert not (tmp_path / "x.pt").exists()


# ---------------------------------------------------------------------- determinism
def _state_digest(cal) -> str:
    h = hashlib.sha256()
    for key, value in sorted(cal.state_dict().items()):
        h.update(key.encode())
        h.update(value.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("method", METHODS)
def test_fit_is_deterministic(method: str, data) -> None:
    outputs, head, _ = data
    first, report = fit(method, outputs, head, seed=7, steps=30)
    again, _ = fit(method, outputs, head, seed=7, steps=30)
    other, _ = fit(method, outputs, head, seed=8, steps=30)
    assert _state_digest(first) == _state_digest(again)
    assert _state_digest(first) != _state_digest(other)
    # A second fit of the same module starts afresh and lands on the same parameters.
    fit_calibrator(first, outputs, head=head, epochs=1000, max_steps=30, lr=3e-3, batch_size=2000,
              generator=torch.Generator().manual_seed(7))
    assert _state_digest(first) == _state_digest(again)
    assert report.steps == 30


_SUBPROCESS = """
import sys, torch
sys.path.insert(0, {tests!r})
from test_calibration import synthetic, fit, _state_digest
torch.set_num_threads(1)
outputs, head, _ = synthetic(3000, t_true=2.5)
print(_state_digest(fit("reliocc_cal", outputs, head, seed=7, steps=10)[0]))
"""


def test_fit_is_deterministic_across_processes() -> None:
    code = _SUBPROCESS.format(tests=str(Path(__file__).parent))
    run = lambda: subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                 cwd=ROOT).stdout.strip()
    first = run()
    assert len(first) == 64
    torch_threads = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        outputs, head, _ = synthetic(3000, t_true=2.5)
        assert _state_digest(fit("reliocc_cal", outputs, head, seed=7, steps=10)[0]) == first
    finally:
        torch.set_num_threads(torch_threads)


# ---------------------------------------------------------------------- fitting details and errors
def test_head_stays_frozen_and_flags_restored(data) -> None:
    outputs, head, _ = data
    before = {k: v.clone() for k, v in head.state_dict().items()}
    head.train()
    fit("reliocc_cal", outputs, head, steps=20)
    assert all(torch.equal(before[k], v) for k, v in head.state_dict().items())
    assert all(p.requires_grad for p in head.parameters()) and head.training
    assert all(p.grad is None for p in head.parameters())


def test_report_counts_steps_and_epochs(data) -> None:
    outputs, head, _ = data
    cal = build_calibrator("temps", config("temps"), C, D)
    report = fit_calibrator(cal, outputs, epochs=2, lr=1e-3, batch_size=7000, generator=torch.Generator().manual_seed(0))
    assert (report.steps, report.epochs, report.voxels) == (2 * math.ceil(20_000 / 7000), 2, 20_000)
    assert set(report.epoch_losses[0]) == {"nll", "total"}
    report = fit_calibrator(cal, outputs, epochs=5, max_steps=4, lr=1e-3, batch_size=7000, generator=torch.Generator().manual_seed(0))
    assert (report.steps, report.epochs) == (4, 2)


def test_config_errors() -> None:
    with pytest.raises(ConfigError, match="unknown calibration method 'tempS'.*temps"):
        build_calibrator("tempS", {}, C, D)
    with pytest.raises(ConfigError, match=r"models.offline.temps.init_temp: unknown key \(and 1 more\)"):
        build_calibrator("temps", {"init_temp": 1.0}, C, D)
    with pytest.raises(ConfigError, match="models.offline.diris.odir_mu: missing key"):
        build_calibrator("diris", {"odir_lambda": 0.1}, C, D)
    with pytest.raises(ConfigError, match="models.offline.reliocc_cal.affine: Input should be a valid boolean"):
        build_calibrator("reliocc_cal", config("reliocc_cal", affine="maybe"), C, D)
    with pytest.raises(ConfigError, match="reliocc_cal.hidden: Input should be a valid integer"):
        build_calibrator("reliocc_cal", config("reliocc_cal", hidden=2.5), C, D)
    with pytest.raises(ConfigError, match="init_t1 > init_t2"):
        build_calibrator("depts", config("depts", init_t1=0.5), C, D)
    with pytest.raises(ConfigError, match="miscoverage"):
        build_calibrator("metac", config("metac", miscoverage=1.0), C, D)


def test_input_errors(data) -> None:
    outputs, head, _ = data
    gen = torch.Generator()
    kwargs = dict(epochs=1, lr=1e-3, batch_size=100, generator=gen)
    rel = build_calibrator("reliocc_cal", config("reliocc_cal"), C, D)
    with pytest.raises(ConfigError, match="needs the voxel features"):
        rel(outputs.logits)
    with pytest.raises(ConfigError, match=r"features must be \(20000, 24\)"):
        rel(outputs.logits, features=outputs.features[:, :3])
    with pytest.raises(ConfigError, match="completion head"):
        fit_calibrator(rel, outputs, head=None, **kwargs)
    depts = build_calibrator("depts", config("depts"), C, D)
    with pytest.raises(ConfigError, match="needs the voxel-centre depth"):
        depts(outputs.logits)
    temps = build_calibrator("temps", config("temps"), C, D)
    with pytest.raises(ConfigError, match=r"logits must be \(N, 20\)"):
        temps(outputs.logits[:, :5])
    bad = VoxelOutputs(logits=outputs.logits, features=outputs.features,
                       labels=outputs.labels.clone().index_fill_(0, torch.tensor([0]), 255), depth=outputs.depth)
    with pytest.raises(ConfigError, match="labels must be int64 in 0..19"):
        fit_calibrator(temps, bad, **kwargs)
    nan = VoxelOutputs(logits=outputs.logits.clone().index_fill_(0, torch.tensor([3]), float("nan")),
                       features=outputs.features, labels=outputs.labels, depth=outputs.depth)
    with pytest.raises(ConfigError, match="NaN or inf"):
        fit_calibrator(temps, nan, **kwargs)
    with pytest.raises(ConfigError, match="batch_size >= 1"):
        fit_calibrator(temps, outputs, epochs=1, lr=1e-3, batch_size=0, generator=gen)
    negative = VoxelOutputs(logits=outputs.logits, features=outputs.features, labels=outputs.labels,
                            depth=-outputs.depth)
    with pytest.raises(ConfigError, match="depth must be finite and >= 0"):
        fit_calibrator(depts, negative, **kwargs)


@pytest.mark.parametrize("path", ["params.yaml", "configs/tiny.yaml"])
def test_params_sections_build_every_method(path: str) -> None:
    sections = offline_sections(ROOT / path)
    for method in METHODS:
        config = getattr(sections, CONFIG_SECTIONS[method])
        cal = build_calibrator(method, config, C, D)
        expected = dataclasses.replace(config, affine=False) if method == "reliocc_cal_noaffine" else config
        assert cal.name == method and cal.cfg == expected
        assert build_calibrator(method, dataclasses.asdict(config), C, D).cfg == expected  # as stored in a file
