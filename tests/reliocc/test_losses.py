"""Losses on hand-built cases and against naive loop references."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

from reliocc.classes import IGNORE, NUM_CLASSES
from reliocc.losses.weights import OccupancyLossWeights
from reliocc.errors import ConfigError
from reliocc.schema import parse
from reliocc.losses.objective import Objective, loss_terms
from reliocc.losses.occupancy import class_weights, geo_scal_loss, occupancy_loss, sem_scal_loss, valid_voxels, weighted_cross_entropy
from reliocc.losses.uncertainty import absolute_uncertainty_loss, gaussian_kl, hau_loss, mix_pairs, relative_uncertainty_loss
from reliocc.models.factory import build_model
from reliocc.methods.registry import parse_method

from tests.reliocc.fake_camera_batch import METHODS, small_model, GRID, SMALL_ARCH, make_batch


def _case(n: int = 50, c: int = 5, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, c, generator=g) * 2, torch.randint(0, c, (n,), generator=g)


def test_class_weights_formula_and_clamp() -> None:
    counts = torch.tensor([5.4e9, 1.2e5, 10.0, 1.0, 0.0])
    w = class_weights(counts)
    for i, n in enumerate([5.4e9, 1.2e5, 10.0]):
        assert math.isclose(float(w[i]), 1 / math.log(n + 0.001), rel_tol=1e-6)
    assert math.isclose(float(w[3]), 1 / math.log(math.e + 0.001), rel_tol=1e-6)
    assert float(w[3]) == float(w[4]) and bool((w > 0).all()) and float(w.max()) <= 1.0
    with pytest.raises(ConfigError, match="non-negative"):
        class_weights(torch.tensor([1.0, -1.0]))


def test_weighted_ce_matches_naive() -> None:
    logits, labels = _case()
    w = torch.rand(5) + 0.1
    num = sum(float(w[y]) * -float(F.log_softmax(z, 0)[y]) for z, y in zip(logits, labels))
    den = sum(float(w[y]) for y in labels)
    assert math.isclose(float(weighted_cross_entropy(logits, labels, w)), num / den, rel_tol=1e-5)


def test_valid_voxels_drop_ignore() -> None:
    logits = torch.randn(2, 3, 4, 4, 2)
    labels = torch.randint(0, 3, (2, 4, 4, 2))
    labels[0, 0] = IGNORE
    flat_logits, flat_labels, mask = valid_voxels(logits, labels)
    assert flat_labels.numel() == int((labels != IGNORE).sum()) and bool((flat_labels != IGNORE).all())
    torch.testing.assert_close(flat_logits, logits.movedim(1, -1)[labels != IGNORE])


def _bce1(x: float) -> float:
    return -math.log(max(x, 1e-30))


def _naive_affinity(p: list[float], t: list[float]) -> float:
    tp = sum(a * b for a, b in zip(p, t))
    loss = 0.0
    if sum(p) > 0:
        loss += _bce1(tp / sum(p))
    if sum(t) > 0:
        loss += _bce1(tp / sum(t))
    negatives = sum(1 - b for b in t)
    if negatives > 0:
        loss += _bce1(sum((1 - a) * (1 - b) for a, b in zip(p, t)) / negatives)
    return loss


def test_geo_scal_matches_naive() -> None:
    logits, labels = _case(40, 4, seed=1)
    probs = torch.softmax(logits, 1)
    p_occ = (1 - probs[:, 0]).tolist()
    t = [float(y != 0) for y in labels.tolist()]
    assert math.isclose(float(geo_scal_loss(logits, labels)), _naive_affinity(p_occ, t), rel_tol=1e-5)


def test_sem_scal_matches_naive_over_present_classes() -> None:
    logits, labels = _case(40, 6, seed=2)
    labels[labels == 4] = 3  # class 4 absent: skipped
    probs = torch.softmax(logits, 1)
    present = sorted(set(labels.tolist()))
    expected = sum(_naive_affinity(probs[:, c].tolist(), [float(y == c) for y in labels.tolist()]) for c in present) / len(present)
    assert math.isclose(float(sem_scal_loss(logits, labels)), expected, rel_tol=1e-5)


def test_affinity_gradients_stay_finite_when_a_class_is_never_hit() -> None:
    # Class 2 is present but gets ~0 probability: recall ratio ~ 0, log clamped, gradient finite.
    labels = torch.tensor([0, 1, 2, 2])
    logits = torch.tensor([[9.0, 0, -200], [0, 9.0, -200], [0, 9.0, -200], [9.0, 0, -200]], requires_grad=True)
    (sem_scal_loss(logits, labels) + geo_scal_loss(logits, labels)).backward()
    assert bool(torch.isfinite(logits.grad).all())


def test_affinity_losses_reward_the_right_prediction() -> None:
    labels = torch.tensor([0, 0, 1, 2, 2])
    good = F.one_hot(labels, 3).float() * 10
    bad = F.one_hot((labels + 1) % 3, 3).float() * 10
    assert geo_scal_loss(good, labels) < 1e-3 < geo_scal_loss(bad, labels)
    assert sem_scal_loss(good, labels) < 1e-3 < sem_scal_loss(bad, labels)


def test_occupancy_loss_terms_and_empty_input() -> None:
    logits, labels = _case()
    terms = occupancy_loss(logits, labels, None)
    assert set(terms) == {"ce", "geo_scal", "sem_scal"}
    none = occupancy_loss(logits[:0].requires_grad_(), labels[:0], None)
    assert all(float(v.detach()) == 0 for v in none.values())


def test_absolute_loss_is_ce_of_the_sampled_logits() -> None:
    logits, labels = _case()
    sigma = torch.rand(50) + 0.5
    got = absolute_uncertainty_loss(logits, sigma, labels, None, torch.Generator().manual_seed(3))
    eps = torch.randn(logits.shape, generator=torch.Generator().manual_seed(3))
    assert math.isclose(float(got), float(F.cross_entropy(logits + sigma[:, None] * eps, labels)), rel_tol=1e-6)
    tiny = absolute_uncertainty_loss(logits, torch.full((50,), 1e-8), labels, None, torch.Generator().manual_seed(3))
    assert math.isclose(float(tiny), float(F.cross_entropy(logits, labels)), rel_tol=1e-5)


def test_absolute_loss_shrinks_sigma_fastest_where_the_softmax_is_spread() -> None:
    # E[CE(z + sigma eps)] grows with sigma (cross entropy is convex in the logits), at a rate
    # ~ sigma * (1 - sum p^2): a spread softmax pushes sigma down hard, a confident one barely.
    labels = torch.tensor([0, 0])
    logits = torch.tensor([[8.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    sigma = torch.tensor([1.0, 1.0], requires_grad=True)
    total = sum(absolute_uncertainty_loss(logits, sigma, labels, None, torch.Generator().manual_seed(s)) for s in range(400))
    total.backward()
    assert sigma.grad[1] > sigma.grad[0] > 0


def test_hau_attenuates_confident_errors() -> None:
    # Kendall's -log mean_t softmax: noise helps a confidently wrong voxel (sigma pushed up)
    # and hurts a confidently right one (sigma pushed down).
    labels = torch.tensor([0, 0])
    logits = torch.tensor([[6.0, 0.0, 0.0], [-6.0, 0.0, 0.0]])
    sigma = torch.tensor([1.0, 1.0], requires_grad=True)
    total = sum(hau_loss(logits, sigma, labels, None, 10, torch.Generator().manual_seed(s)) for s in range(100))
    total.backward()
    assert sigma.grad[0] > 0 > sigma.grad[1]


def test_mix_lambda_gives_the_more_uncertain_voxel_the_larger_share() -> None:
    features = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    sigma = torch.tensor([3.0, 1.0])  # voxel 0 is the more uncertain one
    partner = torch.tensor([1, 0])
    mixed, lam = mix_pairs(features, sigma, partner)
    torch.testing.assert_close(lam, torch.tensor([0.75, 0.25]))
    torch.testing.assert_close(mixed[0], torch.tensor([0.75, 0.25]))  # closer to v_0, the uncertain one
    torch.testing.assert_close(mixed[1], torch.tensor([0.75, 0.25]))  # same pair seen from voxel 1
    assert float(lam[0]) > 0.5


def test_relative_loss_matches_naive_loop() -> None:
    g = torch.Generator().manual_seed(0)
    n, d, c = 12, 4, 5
    features = torch.randn(n, d, generator=g)
    sigma = torch.rand(n, generator=g) + 0.1
    labels = torch.randint(0, c, (n,), generator=g)
    head = torch.nn.Linear(d, c)
    w = torch.rand(c, generator=g) + 0.2
    got = relative_uncertainty_loss(features, sigma, labels, head, w, torch.Generator().manual_seed(5))
    partner = torch.randperm(n, generator=torch.Generator().manual_seed(5))
    num = den = 0.0
    for i in range(n):
        j = int(partner[i])
        head.requires_grad_(False)
        lam = float(sigma[i] / (sigma[i] + sigma[j]))
        logp = F.log_softmax(head(lam * features[i] + (1 - lam) * features[j]), 0)
        loss_i = -0.5 * float(logp[labels[i]] + logp[labels[j]])
        weight = 0.5 * float(w[labels[i]] + w[labels[j]])
        num += weight * loss_i
        den += weight
    assert math.isclose(float(got.detach()), num / den, rel_tol=1e-5)


def test_relative_loss_lowers_sigma_of_the_confident_voxel() -> None:
    # Paper section 4: when v_i is the confidently predicted one, a small share of it suffices,
    # so L_ru pushes sigma_i down and sigma_j up. v_0 = (3, 0) is a strong class-0 feature,
    # v_1 = (0, 1) a weak class-1 one; the head reads class k from coordinate k.
    features = torch.tensor([[3.0, 0.0], [0.0, 1.0]])
    labels = torch.tensor([0, 1])
    head = torch.nn.Linear(2, 2, bias=False)
    with torch.no_grad():
        head.weight.copy_(torch.eye(2) * 4)
    sigma = torch.tensor([1.0, 1.0], requires_grad=True)
    partner = torch.tensor([1, 0])
    mixed, _ = mix_pairs(features, sigma, partner)
    target = torch.full((2, 2), 0.5)
    loss = -(target * F.log_softmax(head(mixed), 1)).sum(1).mean()
    loss.backward()
    assert sigma.grad[0] > 0 > sigma.grad[1]
    # The same through the library function (any permutation of 2 voxels pairs them or self-pairs).
    sigma2 = torch.tensor([1.0, 1.0], requires_grad=True)
    for seed in range(20):
        relative_uncertainty_loss(features, sigma2, labels, head, None, torch.Generator().manual_seed(seed)).backward()
    assert sigma2.grad[0] > 0 > sigma2.grad[1]


def test_hau_matches_naive_and_reduces_to_ce() -> None:
    logits, labels = _case(20, 4)
    sigma = torch.rand(20) + 0.2
    t = 6
    got = hau_loss(logits, sigma, labels, None, t, torch.Generator().manual_seed(1))
    g = torch.Generator().manual_seed(1)
    probs = torch.stack([torch.softmax(logits + sigma[:, None] * torch.randn(logits.shape, generator=g), 1) for _ in range(t)])
    naive = -torch.log(probs.mean(0).gather(1, labels[:, None])).mean()
    assert math.isclose(float(got), float(naive), rel_tol=1e-5)
    tiny = hau_loss(logits, torch.full((20,), 1e-8), labels, None, 3, torch.Generator())
    assert math.isclose(float(tiny), float(F.cross_entropy(logits, labels)), rel_tol=1e-5)
    one = hau_loss(logits, sigma, labels, None, 1, torch.Generator().manual_seed(9))
    au = absolute_uncertainty_loss(logits, sigma, labels, None, torch.Generator().manual_seed(9))
    assert math.isclose(float(one), float(au), rel_tol=1e-6)
    with pytest.raises(ConfigError, match="samples"):
        hau_loss(logits, sigma, labels, None, 0, torch.Generator())


def test_gaussian_kl() -> None:
    assert float(gaussian_kl(torch.zeros(3, 4), torch.ones(3, 4))) == 0.0
    mu, sigma = torch.tensor([[1.0, -2.0]]), torch.tensor([[0.5, 2.0]])
    naive = sum(0.5 * (s * s + m * m - math.log(s * s) - 1) for m, s in zip([1.0, -2.0], [0.5, 2.0])) / 2
    assert math.isclose(float(gaussian_kl(mu, sigma)), naive, rel_tol=1e-6)


def test_loss_terms_per_method() -> None:
    assert loss_terms(parse_method("baseline", METHODS["baseline"])) == ("ce", "geo_scal", "sem_scal")
    assert loss_terms(parse_method("reliocc", METHODS["reliocc"]))[-2:] == ("au", "ru")
    assert loss_terms(parse_method("reliocc_abs", METHODS["reliocc_abs"]))[-1] == "au"
    assert loss_terms(parse_method("reliocc_rel", METHODS["reliocc_rel"]))[-1] == "ru"
    assert loss_terms(parse_method("hau", METHODS["hau"]))[-1] == "hau"
    assert loss_terms(parse_method("dul", METHODS["dul"]))[-2:] == ("dul_ce", "kl")


def test_reliocc_objective_total_is_the_weighted_sum() -> None:
    model = small_model("reliocc", method={**METHODS["reliocc"], "alpha": 2.0, "beta": 3.0}).train()
    objective = Objective(model, torch.rand(NUM_CLASSES) + 0.5)
    total, terms = objective(make_batch(2, 2), torch.Generator().manual_seed(0))
    expected = terms["ce"] + terms["geo_scal"] + terms["sem_scal"] + 2.0 * terms["au"] + 3.0 * terms["ru"]
    assert math.isclose(float(total.detach()), float(expected), rel_tol=1e-5)


def test_occupancy_term_weights() -> None:
    model = small_model("baseline").train()
    weights = OccupancyLossWeights(ce=2.0, geo_scal=0.5, sem_scal=0.0)
    total, terms = Objective(model, None, weights)(make_batch(2, 2), torch.Generator().manual_seed(0))
    assert math.isclose(float(total.detach()), float(2.0 * terms["ce"] + 0.5 * terms["geo_scal"]), rel_tol=1e-5)


def test_objective_rejects_wrong_weights() -> None:
    with pytest.raises(ConfigError, match="class weights"):
        Objective(small_model("baseline"), torch.ones(3))
    with pytest.raises(ConfigError, match="train.occupancy_loss.dice: unknown key"):
        parse(OccupancyLossWeights, {"ce": 1.0, "geo_scal": 1.0, "sem_scal": 1.0, "dice": 1.0}, "train.occupancy_loss")
    with pytest.raises(ConfigError, match="train.occupancy_loss.ce must be >= 0"):
        OccupancyLossWeights(ce=-1.0, geo_scal=1.0, sem_scal=1.0)
