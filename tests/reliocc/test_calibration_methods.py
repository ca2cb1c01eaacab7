"""Each calibration method's own rule on hand-built cases, against naive references."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
import torch
import torch.nn.functional as F
import yaml
from torch import nn

from reliocc.calibration.config import MIN_DEPTH_SCALE, MIN_TEMPERATURE, OfflineConfigs
from reliocc.calibration.diris import odir_penalty
from reliocc.calibration.fitting import fit_calibrator
from reliocc.calibration.metac import KEEP_MARGIN, entropy_threshold
from reliocc.calibration.registry import CONFIG_SECTIONS, build_calibrator
from reliocc.calibration.scores import calibration_scores, predictive_entropy
from reliocc.losses.uncertainty import absolute_uncertainty_loss, mix_pairs, relative_uncertainty_loss
from reliocc.schema import parse
from reliocc.classes import EMPTY
from reliocc.models.outputs import VoxelOutputs

ROOT = Path(__file__).resolve().parents[2]
C, D = 20, 6


def config(method: str, **changes: object) -> dict:
    sections = parse(OfflineConfigs, yaml.safe_load((ROOT / "params.yaml").read_text())["models"]["offline"])
    return {**dataclasses.asdict(getattr(sections, CONFIG_SECTIONS[method])), **changes}


# ---------------------------------------------------------------------- scores
def test_entropy_matches_naive_and_survives_underflow() -> None:
    logits = torch.randn(50, C, generator=torch.Generator().manual_seed(0)) * 3
    p = logits.double().softmax(-1)
    naive = -(p * p.log()).sum(-1)
    torch.testing.assert_close(predictive_entropy(logits).double(), naive, rtol=1e-5, atol=1e-6)
    confident = torch.zeros(3, C)
    confident[:, 4] = 1e4  # every other probability underflows to exactly 0 in float32
    assert (confident.softmax(-1) == 0).any()
    naive_bad = -(confident.softmax(-1) * confident.softmax(-1).log()).sum(-1)
    assert torch.isnan(naive_bad).all()  # the Calib3D formula
    entropy = predictive_entropy(confident)
    assert torch.isfinite(entropy).all() and (entropy == 0).all()
    assert float(predictive_entropy(torch.zeros(1, C))) == pytest.approx(math.log(C))


def test_calibration_scores_ece_matches_naive_loop() -> None:
    g = torch.Generator().manual_seed(1)
    probs = torch.randn(3000, C, generator=g).mul(2).softmax(-1)
    labels = torch.randint(0, C, (3000,), generator=g)
    conf, pred = probs.max(-1)
    total = 0.0
    for b in range(15):
        lo, hi = b / 15, (b + 1) / 15
        inside = (conf > lo) & (conf <= hi)
        if inside.any():
            total += float(inside.sum()) / 3000 * abs(float(conf[inside].mean()) - float((pred[inside] == labels[inside]).float().mean()))
    outputs = VoxelOutputs(logits=probs.log(), features=torch.zeros(3000, D), labels=labels, depth=torch.ones(3000))
    assert calibration_scores(outputs, None, chunk=1000)["ece"] == pytest.approx(total, abs=1e-6)


# ---------------------------------------------------------------------- DiriS
def test_odir_penalty_on_hand_built_matrix() -> None:
    weight = torch.tensor([[2.0, 1.0, -1.0], [0.5, 3.0, 0.0], [0.0, 2.0, -4.0]])
    bias = torch.tensor([1.0, -2.0, 0.5])
    off = 1.0**2 + 1.0**2 + 0.5**2 + 0.0 + 0.0 + 2.0**2  # diagonal 2, 3, -4 not penalised
    expected = 0.3 / (3 * 2) * off + 0.7 / 3 * (1.0 + 4.0 + 0.25)
    assert float(odir_penalty(weight, bias, 0.3, 0.7)) == pytest.approx(expected)
    assert float(odir_penalty(torch.eye(3) * 5, torch.zeros(3), 1.0, 1.0)) == 0.0


def test_diris_formula() -> None:
    cal = build_calibrator("diris", config("diris"), 4, 1)
    with torch.no_grad():
        cal.weight.copy_(torch.tensor([[1.0, 0.2, 0, 0], [0, 0.5, 0, 0], [0.1, 0, 2.0, 0], [0, 0, 0, 1.0]]))
        cal.bias.copy_(torch.tensor([0.1, -0.2, 0.3, 0.0]))
        z = torch.tensor([[1.0, 2.0, -1.0, 0.5]])
        expected = torch.softmax(cal.weight @ torch.log_softmax(z, -1)[0] + cal.bias, -1)
        torch.testing.assert_close(cal(z)[0], expected)
    terms = cal.loss_terms(cal.take(VoxelOutputs(logits=z, features=torch.zeros(1, 1), labels=torch.tensor([1]),
                                                  depth=torch.zeros(1)), torch.tensor([0])), head=None, generator=None)
    assert set(terms) == {"nll", "odir"}
    assert float(terms["odir"].detach()) == pytest.approx(float(odir_penalty(cal.weight, cal.bias, 0.01, 0.01).detach()))


# ---------------------------------------------------------------------- MetaC
def _entropy_outputs() -> VoxelOutputs:
    """Voxels with a spread of entropies; 80 % correct, wrong ones concentrated at high entropy."""
    g = torch.Generator().manual_seed(2)
    n = 4000
    scale = torch.linspace(0.05, 3.0, n)  # logit scale: low = high entropy
    logits = torch.randn(n, C, generator=g) / scale[:, None]
    labels = logits.argmax(-1).clone()
    wrong = torch.rand(n, generator=g) < torch.linspace(0.05, 0.35, n)
    labels[wrong] = (labels[wrong] + 1) % C
    return VoxelOutputs(logits=logits, features=torch.zeros(n, D), labels=labels, depth=torch.ones(n))


def test_metac_threshold_is_the_quantile_of_held_out_correct_voxels() -> None:
    outputs = _entropy_outputs()
    cal = build_calibrator("metac", config("metac", miscoverage=0.1, threshold_samples=300), C, D)
    report = fit_calibrator(cal, outputs, epochs=2, lr=1e-2, batch_size=500, generator=torch.Generator().manual_seed(3))
    entropy = predictive_entropy(outputs.logits)
    correct = (outputs.logits.argmax(-1) == outputs.labels).nonzero().squeeze(1)
    assert report.info["threshold_samples"] == 300 == min(correct.numel() // 10, 300)
    # Replay the held-out draw: the first n1 of a generator permutation of the correct voxels.
    order = torch.randperm(correct.numel(), generator=torch.Generator().manual_seed(3))
    held = entropy[correct[order[:300]]].double().sort().values
    expected = float(held[math.ceil(0.9 * 299)])  # 'higher' quantile at q = 0.9 over 300 samples
    assert float(cal.threshold) == pytest.approx(expected, rel=1e-6)
    assert expected == pytest.approx(entropy_threshold(entropy[correct[order[:300]]], 0.1))
    assert float((held >= expected).double().mean()) <= 0.1 + 1 / 300
    # The gradient loop only saw accepted voxels outside the held-out set.
    assert report.voxels == int((entropy < expected).sum()) - int((entropy[correct[order[:300]]] < expected).sum())


def test_metac_rejects_to_uniform_and_empty() -> None:
    outputs = _entropy_outputs()
    cal = build_calibrator("metac", config("metac"), C, D)
    fit_calibrator(cal, outputs, epochs=1, lr=1e-2, batch_size=500, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        probs = cal(outputs.logits)
    rejected = predictive_entropy(outputs.logits) >= cal.threshold
    assert 0 < int(rejected.sum()) < len(outputs)
    assert torch.equal(probs[rejected], torch.full_like(probs[rejected], 1.0 / C))
    assert (probs[rejected].argmax(-1) == EMPTY).all()
    accepted = ~rejected
    expected = (outputs.logits[accepted] / cal.temperature.detach()).softmax(-1)
    torch.testing.assert_close(probs[accepted], expected)
    # Accepted voxels keep their prediction; rejected ones all become empty.
    assert torch.equal(probs[accepted].argmax(-1), outputs.logits[accepted].argmax(-1))


def test_metac_keep_is_metac_with_the_argmax_kept() -> None:
    """Same threshold and temperature as MetaC from the same stream; accepted voxels identical; rejected ones the
    uniform distribution with the tie broken towards the network's argmax: confidence 1/C + margin (1 - 1/C)."""
    outputs = _entropy_outputs()
    fitted = {}
    for name in ("metac", "metac_keep"):
        cal = build_calibrator(name, config(name), C, D)
        fit_calibrator(cal, outputs, epochs=1, lr=1e-2, batch_size=500, generator=torch.Generator().manual_seed(3))
        fitted[name] = cal
    metac, keep = fitted["metac"], fitted["metac_keep"]
    assert keep.fit_stream == "metac" and CONFIG_SECTIONS["metac_keep"] == "metac"
    assert float(keep.threshold) == float(metac.threshold) and float(keep.temperature.detach()) == float(metac.temperature.detach())
    with torch.no_grad():
        p_metac, p_keep = metac(outputs.logits), keep(outputs.logits)
        log_p = keep.log_probs(outputs.logits)
    rejected = ~keep.accepted(outputs.logits)
    assert 0 < int(rejected.sum()) < len(outputs)
    assert torch.equal(p_keep[~rejected], p_metac[~rejected])
    top = outputs.logits.argmax(-1)
    assert torch.equal(p_keep.argmax(-1), top)  # every voxel, rejected ones included
    rows = p_keep[rejected].double()
    others = rows.scatter(1, top[rejected][:, None], math.nan)
    torch.testing.assert_close(rows.max(-1).values, torch.full((len(rows),), 1 / C + KEEP_MARGIN * (1 - 1 / C), dtype=torch.double))
    torch.testing.assert_close(others.nan_to_num(-1).max(-1).values, torch.full((len(rows),), (1 - KEEP_MARGIN) / C, dtype=torch.double))
    assert float(others.nan_to_num(1).min()) == float(others.nan_to_num(-1).max())  # the others: all equal
    torch.testing.assert_close(rows.sum(-1), torch.ones(len(rows), dtype=torch.double))
    torch.testing.assert_close(log_p.exp(), p_keep)
    # The margin survives float16: the saved confidence and any half-precision copy keep the argmax.
    assert torch.equal(p_keep[rejected].half().argmax(-1), top[rejected])


def test_metac_keep_breaks_ties_of_the_logits_as_argmax_does() -> None:
    """A rejected voxel whose logits tie keeps the first of the equal maxima, as ``argmax`` of the logits does."""
    logits = torch.zeros(2, C)
    logits[0, [3, 7]] = 1e-3  # nearly uniform: rejected; argmax 3 (first of the tie)
    cal = build_calibrator("metac_keep", config("metac_keep"), C, D)
    with torch.no_grad():
        cal.threshold.fill_(0.1)
        probs = cal(logits)
    assert probs.argmax(-1).tolist() == [3, 0] == logits.argmax(-1).tolist()


def test_metac_without_correct_voxels_is_an_error() -> None:
    logits = torch.randn(100, C, generator=torch.Generator().manual_seed(0))
    labels = (logits.argmax(-1) + 1) % C
    cal = build_calibrator("metac", config("metac"), C, D)
    with pytest.raises(Exception, match="no correctly classified"):
        fit_calibrator(cal, VoxelOutputs(logits=logits, features=torch.zeros(100, D), labels=labels, depth=torch.ones(100)),
                epochs=1, lr=1e-3, batch_size=10, generator=torch.Generator())


# ---------------------------------------------------------------------- DeptS
def test_depts_depth_and_entropy_rule() -> None:
    cal = build_calibrator("depts", config("depts", threshold=1.0), C, D)
    with torch.no_grad():
        cal.log_t1.fill_(math.log(2.0))
        cal.log_t2.fill_(math.log(0.5))
        cal.k1.fill_(0.05)
        cal.k2.fill_(0.5)
    g = torch.Generator().manual_seed(4)
    logits = torch.randn(400, C, generator=g) * torch.linspace(0.1, 6, 400)[:, None]
    depth = torch.rand(400, generator=g) * 60
    with torch.no_grad():
        probs = cal(logits, depth=depth)
    p = logits.double().softmax(-1)
    high = -(p * p.clamp_min(1e-300).log()).sum(-1) > 1.0
    assert 0 < int(high.sum()) < 400
    tau = (0.05 * depth.double() + 0.5) * torch.where(high, 2.0, 0.5)
    torch.testing.assert_close(probs.double(), (logits.double() / tau[:, None]).softmax(-1), rtol=1e-4, atol=1e-6)
    # Same logits, farther away -> a higher temperature -> lower confidence (k1 > 0).
    z = logits[:1].expand(3, C)
    with torch.no_grad():
        conf = cal(z, depth=torch.tensor([5.0, 20.0, 50.0])).max(-1).values
    assert conf[0] > conf[1] > conf[2]


def test_depts_temperature_stays_positive_and_entropy_guarded() -> None:
    cal = build_calibrator("depts", config("depts"), C, D)
    with torch.no_grad():
        cal.k1.fill_(-1.0)  # k1 d + k2 < 0 beyond 1 m: Calib3D would flip the logits' sign
    logits = torch.zeros(2, C)
    logits[:, 3] = torch.tensor([5.0, 1e4])  # the second one underflows every other probability
    depth = torch.tensor([30.0, 30.0])
    with torch.no_grad():
        tau = cal.temperature(logits, depth)
        probs = cal(logits, depth=depth)
    assert torch.isfinite(probs).all() and (tau > 0).all()
    # Both voxels: alpha clamped at the floor; the underflowing one has entropy 0, so it is in the
    # low-entropy group (T2 = 0.9), not sent to T1 by a NaN entropy.
    assert float(tau[1]) == pytest.approx(MIN_DEPTH_SCALE * 0.9)
    assert torch.equal(probs.argmax(-1), torch.tensor([3, 3]))


# ---------------------------------------------------------------------- ReliOcc uncertainty-aware calibration
def test_mix_gives_the_more_uncertain_voxel_the_larger_share() -> None:
    features = torch.eye(3)
    _, lam = mix_pairs(features, torch.tensor([3.0, 1.0, 2.0]), torch.tensor([1, 0, 2]))
    torch.testing.assert_close(lam, torch.tensor([0.75, 0.25, 0.5]))


def _reliocc_batch(method: str):
    """A ReliOcc-family calibrator reset from a seeded generator, a batch of 64 random voxels, a head
    and the generator (its state after the draws)."""
    cal = build_calibrator(method, config(method), C, D)
    g = torch.Generator().manual_seed(5)
    cal.reset_parameters(g)
    outputs = VoxelOutputs(logits=torch.randn(64, C, generator=g), features=torch.randn(64, D, generator=g),
                           labels=torch.randint(0, C, (64,), generator=g), depth=torch.ones(64))
    return cal, cal.take(outputs, torch.arange(64)), nn.Linear(D, C), g


def test_offline_uncertainty_terms_are_the_online_losses_with_the_papers_target() -> None:
    """L_au is the online loss without class weights; L_ru twice the online (halved-target) loss:
    the paper's offline target onehot(y_i) + onehot(y_j) sums to 2."""
    cal, batch, head, g = _reliocc_batch("reliocc_cal")
    state = g.get_state()
    got = cal.loss_terms(batch, head=head, generator=g)
    g.set_state(state)
    sigma = cal.sigma(batch.features)
    au = absolute_uncertainty_loss(batch.logits, sigma, batch.labels, None, g)
    ru = relative_uncertainty_loss(batch.features, sigma, batch.labels, head, None, g)
    torch.testing.assert_close(got["au"], au)
    torch.testing.assert_close(got["ru"], 2.0 * ru)


@pytest.mark.parametrize(("method", "terms"), [
    ("reliocc_cal", {"calib", "au", "ru"}),
    ("reliocc_cal_scale", {"calib"}),
    ("reliocc_cal_abs", {"calib", "au"}),
    ("reliocc_cal_rel", {"calib", "ru"}),
    ("reliocc_cal_noaffine", {"calib", "au", "ru"}),
])
def test_reliocc_variants_use_their_terms_with_paper_weights(method: str, terms: set[str]) -> None:
    cal, batch, head, g = _reliocc_batch(method)
    got = cal.loss_terms(batch, head=head, generator=g)
    assert set(got) == terms
    assert cal.loss_weights() == {"calib": 4.0, "au": 1.5, "ru": 1.0}
    assert cal.needs_head is ("ru" in terms)
    sigma = cal.sigma(batch.features)
    expected_calib = F.cross_entropy((cal.diag_weight * batch.logits + cal.bias) / cal.temperature(sigma)[:, None],
                                     batch.labels)
    torch.testing.assert_close(got["calib"], expected_calib)


def test_reliocc_temperature_is_linear_in_sigma_and_clamped() -> None:
    cal = build_calibrator("reliocc_cal", config("reliocc_cal"), C, D)
    with torch.no_grad():
        cal.k1.fill_(0.5)
        cal.k2.fill_(0.2)
        torch.testing.assert_close(cal.temperature(torch.tensor([0.0, 1.0, 4.0])), torch.tensor([0.2, 0.7, 2.2]))
        cal.k1.fill_(-1.0)
        assert float(cal.temperature(torch.tensor([5.0]))) == pytest.approx(MIN_TEMPERATURE)
    sigma = cal.sigma(torch.randn(10, D))
    assert (sigma > 0).all()
